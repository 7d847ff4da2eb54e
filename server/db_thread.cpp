#include "server/db_thread.hpp"

#include <boost/asio/steady_timer.hpp>
#include <cstdio>

namespace regimemap::server {

struct DbThread::Timer {
  asio::steady_timer timer;
  std::chrono::milliseconds period;
  std::function<void(schema::Store&)> f;
  Timer(asio::io_context& ioc, std::chrono::milliseconds p, std::function<void(schema::Store&)> fn)
      : timer(ioc), period(p), f(std::move(fn)) {}
};

DbThread::DbThread(std::function<std::unique_ptr<schema::Store>()> open)
    : guard_(asio::make_work_guard(ioc_)) {
  std::promise<void> opened;
  auto ready = opened.get_future();
  thread_ = std::thread([this, &open, &opened]() {
    try {
      store_ = open();
      opened.set_value();
    } catch (...) {
      opened.set_exception(std::current_exception());
      return;
    }
    ioc_.run();
    store_.reset();  // close SQLite on the thread that used it
  });
  try {
    ready.get();
  } catch (...) {
    thread_.join();
    throw;
  }
}

DbThread::~DbThread() {
  // A handler whose timer expired just before the cancel still runs, with no error: it must
  // not arm its timer again, or the context never runs out of work and the join waits
  // forever (a SIGTERM shutdown once hung here).
  asio::post(ioc_, [this]() {
    stopping_ = true;
    for (auto& t : timers_) t->timer.cancel();
  });
  guard_.reset();
  if (thread_.joinable()) thread_.join();
}

void DbThread::every(std::chrono::milliseconds period, std::function<void(schema::Store&)> f) {
  auto t = std::make_shared<Timer>(ioc_, period, std::move(f));
  asio::post(ioc_, [this, t]() {
    if (stopping_) return;
    timers_.push_back(t);
    arm(t);
  });
}

void DbThread::arm(const std::shared_ptr<Timer>& t) {
  t->timer.expires_after(t->period);
  t->timer.async_wait([this, t](const boost::system::error_code& ec) {
    if (ec || stopping_) return;
    try {
      t->f(*store_);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "regimemap serve: periodic database task failed: %s\n", e.what());
    }
    arm(t);
  });
}

}  // namespace regimemap::server
