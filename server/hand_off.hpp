// Runs blocking work on another executor and resumes the awaiting coroutine on its own one with
// the result (or the exception), so a network thread never waits on SQLite, HDF5 or a disk.
#pragma once
#include <boost/asio/associated_executor.hpp>
#include <boost/asio/async_result.hpp>
#include <boost/asio/awaitable.hpp>
#include <boost/asio/executor_work_guard.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/use_awaitable.hpp>
#include <exception>
#include <type_traits>

namespace regimemap::server {

template <class Executor, class F>
auto hand_off(Executor target, F f) -> boost::asio::awaitable<std::invoke_result_t<F>> {
  namespace asio = boost::asio;
  using R = std::invoke_result_t<F>;
  static_assert(std::is_default_constructible_v<R>, "hand_off needs a default result");
  return asio::async_initiate<decltype(asio::use_awaitable), void(std::exception_ptr, R)>(
      [target, f = std::move(f)](auto handler) mutable {
        auto work = asio::make_work_guard(asio::get_associated_executor(handler));
        asio::post(target, [f = std::move(f), handler = std::move(handler),
                            work = std::move(work)]() mutable {
          std::exception_ptr e;
          R r{};
          try {
            r = f();
          } catch (...) {
            e = std::current_exception();
          }
          auto back = work.get_executor();
          asio::post(back, [handler = std::move(handler), e, r = std::move(r)]() mutable {
            std::move(handler)(e, std::move(r));
          });
        });
      },
      asio::use_awaitable);
}

}  // namespace regimemap::server
