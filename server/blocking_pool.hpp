// The threads for blocking file work of requests: HDF5 reads (time series, the completion's
// check of an uploaded run file, checkpoint inspection) and calibration files. A network thread
// hands the work over and awaits it, as it does SQL with DbThread. (HDF5 calls are serialised by
// io's own lock; two threads let a file read overlap another request's disk wait.)
#pragma once
#include <boost/asio/thread_pool.hpp>
#include <cstddef>

#include "server/hand_off.hpp"

namespace regimemap::server {

class BlockingPool {
 public:
  explicit BlockingPool(std::size_t threads) : pool_(threads) {}
  ~BlockingPool() { pool_.join(); }  // finishes what was handed over
  BlockingPool(const BlockingPool&) = delete;
  BlockingPool& operator=(const BlockingPool&) = delete;

  template <class F>
  auto run(F f) {
    return hand_off(pool_.get_executor(), std::move(f));
  }

 private:
  boost::asio::thread_pool pool_;
};

}  // namespace regimemap::server
