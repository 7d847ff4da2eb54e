// Steady-state statistics of a block-averaged time series: start-up transient by MSER
// (White 1997) and standard errors by batch means, merging blocks until adjacent batch means
// are nearly uncorrelated.
#pragma once
#include <vector>

namespace regimemap::engine {

// Number of leading blocks to discard (MSER, searched over the first half).
int mser_truncation(const std::vector<double>& blocks);

struct BatchEstimate {
  double mean = 0;
  double se = 0;
  int batches = 0;
  int batch_size = 1;
};

// Mean and standard error of blocks[first..]; batches of consecutive blocks are merged while
// their lag-1 autocorrelation exceeds max_lag1 and at least min_batches would remain.
BatchEstimate batch_means(const std::vector<double>& blocks, int first, int min_batches = 4,
                          double max_lag1 = 0.2);

}  // namespace regimemap::engine
