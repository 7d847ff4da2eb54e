// The one thread that touches SQLite: network coroutines hand it work and await the result, so
// no network thread ever blocks on the database and the Store needs no locking.
#pragma once
#include <boost/asio/any_io_executor.hpp>
#include <boost/asio/async_result.hpp>
#include <boost/asio/awaitable.hpp>
#include <boost/asio/executor_work_guard.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/use_awaitable.hpp>
#include <exception>
#include <functional>
#include <future>
#include <memory>
#include <thread>
#include <type_traits>

#include "server/hand_off.hpp"
#include "server/store/store.hpp"

namespace regimemap::server {

namespace asio = boost::asio;

class DbThread {
 public:
  // Opens the store on the DB thread; rethrows here if opening fails.
  explicit DbThread(std::function<std::unique_ptr<schema::Store>()> open);
  ~DbThread();  // finishes queued work, closes the store, joins
  DbThread(const DbThread&) = delete;
  DbThread& operator=(const DbThread&) = delete;

  // Runs f(Store&) on the DB thread; the awaiting coroutine resumes on its own executor with
  // f's result, or with f's exception rethrown.
  template <class F>
  auto run(F f) -> asio::awaitable<std::invoke_result_t<F, schema::Store&>> {
    return hand_off(ioc_.get_executor(), [this, f = std::move(f)]() mutable { return f(*store_); });
  }

  // Blocking form for code outside the network threads (start-up, shutdown).
  template <class F>
  auto call(F f) -> std::invoke_result_t<F, schema::Store&> {
    using R = std::invoke_result_t<F, schema::Store&>;
    std::packaged_task<R()> task([this, &f]() { return f(*store_); });
    auto fut = task.get_future();
    asio::post(ioc_, [&task]() { task(); });
    return fut.get();
  }

  // Calls f(Store&) on the DB thread every period (the lease reaper).
  void every(std::chrono::milliseconds period, std::function<void(schema::Store&)> f);

 private:
  struct Timer;
  void arm(const std::shared_ptr<Timer>& t);
  asio::io_context ioc_;
  asio::executor_work_guard<asio::io_context::executor_type> guard_;
  std::unique_ptr<schema::Store> store_;
  std::vector<std::shared_ptr<Timer>> timers_;
  bool stopping_ = false;  // set on the DB thread by the destructor
  std::thread thread_;
};

}  // namespace regimemap::server
