// Internal to the run loop (engine/run_impl.hpp): its parts that do not depend on the compiled
// contact model, compiled once in run_record.cpp instead of in every force-loop variant.
//  - the sampler: a Sample turned into one record row, rows kept per quantity, block means;
//  - the failure checks a user can act on (divergence, overlap, lost stress, runaway energy);
//  - the steady-state detector: MSER cut and batch-means errors after each block, converged or
//    not;
//  - the summary builder: the steady-state statistics of the kept blocks into RunSummary.
#pragma once
#include <string>
#include <vector>

#include "engine/contact/contact_spec.hpp"
#include "engine/measurement.hpp"
#include "engine/particles.hpp"
#include "engine/run.hpp"
#include "engine/shear_box.hpp"
#include "engine/structure.hpp"

namespace regimemap::engine::detail {

// Quantities recorded per sample; the block statistics and the time series share this list.
enum Q {
  kStrain,
  kTime,
  kXX,
  kYY,
  kZZ,
  kXY,
  kYX,  // total
  kCXX,
  kCYY,
  kCZZ,
  kCXY,
  kCYX,  // contact
  kSXX,
  kSYY,
  kSZZ,
  kSXY,
  kSYX,  // streaming
  kZ,
  kT,
  kOverlapMean,
  kOverlapMax,
  kContactForce,
  kSliding,
  kNu,
  kLy,
  kRatioSum,
  kEvents,
  kVxSlab,                            // kProfileSlabs columns: v_x - gamma y per slab
  kNuSlab = kVxSlab + kProfileSlabs,  // kProfileSlabs columns: solid fraction per slab
  kCount = kNuSlab + kProfileSlabs
};
// the quantities' names, in Q order (time-series columns and checkpoint records)
extern const std::vector<std::string> kNames;

// Pressure tensor -> summary components (shear components change sign: they resist shear).
void put_components(const Tensor3& p, double* out);
std::string fmt(double v, int prec = 3);

// The sampler: every sample's row, and the block means (a block is block_strain of strain).
class ShearRecord {
 public:
  ShearRecord();
  // A checkpoint's record, as it was saved.
  ShearRecord(std::vector<std::vector<double>> blocks, std::vector<std::vector<double>> rows,
              std::vector<int> block_first_row);

  // One sample's row (kCount values) from the sample and the slab profile at that time.
  static void row_of(const Sample& s, const SlabProfile& prof, double* rec);
  void add_row(const double* rec);     // kept in the time series
  void accumulate(const double* rec);  // into the open block
  bool block_due(double strain, double block_strain) const;
  void close_block();  // the open block's means (sums for event counts)

  int blocks_closed() const { return static_cast<int>(blocks_[0].size()); }
  std::size_t rows_kept() const { return rows_[0].size(); }
  const std::vector<std::vector<double>>& blocks() const { return blocks_; }
  const std::vector<std::vector<double>>& rows() const { return rows_; }
  const std::vector<int>& block_first_row() const { return block_first_row_; }
  // Time-series rows [from, to) in the run file's columns: the per-sample contact-time ratio in
  // place of the raw sums.
  TimeSeries series(std::size_t from, std::size_t to) const;

 private:
  std::vector<std::vector<double>> blocks_, rows_;
  std::vector<int> block_first_row_{0};
  std::vector<double> acc_;
  double block_max_overlap_ = 0;
  long in_block_ = 0;
};

// Why the run cannot go on at this sample (empty: it can): non-finite stress, overlaps past
// the limits, a solid fraction controlled stress cannot hold, runaway granular temperature.
std::string sample_failure(const double* rec, const Sample& s, const RunParams& prm,
                           double shear_rate, double box_ly);

// The steady-state detector, after each closed block.
struct SteadyState {
  int truncation = 0;   // leading blocks cut (MSER on tau_yy, tau_xy; and nu in stress mode)
  int blocks = 0;       // closed blocks
  bool enough = false;  // at least min_blocks after the cut
  double rel_se_yy = -1, rel_se_xy = -1;  // batch-means relative s.e., -1 until enough
  bool nu_settled = true;  // stress mode: nu's s.e. at its absolute target and no drift
  bool converged = false;
};
SteadyState detect_steady_state(const ShearRecord& r, const RunParams& prm);

// The summary builder: the steady-state statistics of blocks [truncation, blocks) into sm
// (stresses and their scalings, ratio, coordination, overlaps, nu and its drift, stress
// control, homogeneity and Q6 of the final state p, contact-time ratio), the time series into
// series, and the run's outcome: "" when it stands, else the failure (controlled stress not
// held).
std::string build_summary(RunSummary& sm, TimeSeries& series, const ShearRecord& r,
                          const SteadyState& st, const RunParams& prm,
                          const contact::ContactSpec& spec, double shear_rate, double tau0,
                          double strain, const Particles& p, const ShearBox& box);
// The converged / strain_limit status and its reason.
std::pair<std::string, std::string> run_outcome(const RunSummary& sm, const SteadyState& st,
                                                const RunParams& prm);

}  // namespace regimemap::engine::detail
