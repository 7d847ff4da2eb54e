// The HDF5 run file of one run (DESIGN.md section 5) and its XDMF sidecar for ParaView.
//
// Layout (HDF5 C API; H5MD 1.1 for /h5md and /particles):
//   /                      attrs engine_version, created_by = "regimemap"
//   /h5md                  attr version = [1, 1]; /h5md/author (name), /h5md/creator (name,
//   version) /parameters            attr json (canonical parameter JSON) + one scalar attr per
//   RunParams field /timeseries/<column>   1-D double datasets in column order; attr
//   steady_start_row /summary               attr json (the run summary JSON, verbatim), attrs
//   status, reason, and
//                          scalar datasets of the main numbers (stress_yy, stress_yy_se, ...)
//   /particles/all/{position,velocity,angular_velocity,diameter,id}/{step,time,value}
//                          final snapshot, value shape [1, N, 3] or [1, N]
//   /particles/all/box     attrs dimension = 3, boundary = periodic x3, lees_edwards_offset,
//                          shear_rate; datasets edges (3x3 lattice vectors as rows), offset
//   path + ".xdmf"         XDMF 3 sidecar referencing the .h5 by basename
//
// Short strings are fixed-length (H5MD convention); the two JSON attributes are variable-length
// UTF-8 strings. Both files are written to "<name>.tmp" and renamed into place, so a crash never
// leaves a half-written file under the final name.
//
// The serial HDF5 library is not thread-safe: these functions serialise among themselves with a
// mutex, but other HDF5 users in the same process must not run concurrently with them.
#pragma once
#include <map>
#include <string>
#include <vector>

#include "engine/run.hpp"

namespace regimemap::io {

// Writes path (HDF5) and path + ".xdmf". summary_json is the run summary already serialised
// (stored verbatim in /summary attr "json"); params_json is the canonical parameter JSON.
// Throws std::runtime_error naming the path and the failing call; on failure neither final file
// is created or replaced (temporary files are removed).
void write_run_file(const std::string& path, const engine::RunResult& result,
                    const std::string& summary_json, const std::string& params_json);

// A run's time series as it grows, in a file of its own (by convention the run file's path +
// ".partial"): the root attributes and /parameters of a run file, /timeseries/<column> as
// extendable chunked datasets, root attr status = "running". Every append is flushed, so a
// killed run leaves its series up to the last block readable (h5py, read_run_series). The
// finished run is written by write_run_file as before; the partial file is then removed.
class RunFileStream {
 public:
  RunFileStream(const std::string& path, const engine::RunParams& params,
                const std::string& params_json, const std::string& engine_version);
  ~RunFileStream();
  RunFileStream(const RunFileStream&) = delete;
  RunFileStream& operator=(const RunFileStream&) = delete;
  // Rows [first_row, first_row + rows) of the series: first_row must not exceed the rows
  // written (a smaller one overwrites from there, as a resumed run does).
  void append(const engine::TimeSeries& rows, std::size_t first_row);
  std::size_t rows() const;

 private:
  struct Impl;
  Impl* impl_;
};

// The time series of a run file or of a partial one (column name -> values, in column order).
std::vector<std::pair<std::string, std::vector<double>>> read_run_series(const std::string& path);

struct RunFileContents {
  std::string summary_json, params_json;
  std::vector<std::string> series_names;  // in the order they were written
  std::map<std::string, std::vector<double>> series;
  std::vector<double> position_xyz;  // final positions, flattened N*3 (x0 y0 z0 x1 ...)
  int particles = 0;
  int steady_start_row = 0;
};

// Reads back what tests and the server need. Throws std::runtime_error naming the path and the
// failing call if the file is missing or does not have the layout above.
RunFileContents read_run_file(const std::string& path);

}  // namespace regimemap::io
