#pragma once
/// RoD's error policy (STYLE.md): what input or the environment can break returns
/// rod::Expected<T>; nothing throws out of a RoD function.
#include <string>
#include <utility>

#include <tl/expected.hpp>

namespace rod {

/// What went wrong, coarse enough to map onto an exit status or a gRPC status in one switch.
enum class ErrorCode {
  invalid_input,      ///< malformed scene, view, image or option (exit status 2)
  not_found,          ///< a named file or object does not exist (exit status 2)
  unsupported,        ///< valid Radiance input that RoD does not implement yet (exit status 2)
  limit_exceeded,     ///< a size or count over a documented limit (exit status 2)
  io,                 ///< the environment failed: disk full, permission (exit status 1)
  internal,           ///< a library below us failed unexpectedly (exit status 1)
};

struct Error {
  ErrorCode code = ErrorCode::invalid_input;
  std::string message;  ///< one line, "file:line: what: found, expected" where it applies
};

template <typename T>
using Expected = tl::expected<T, Error>;

using tl::unexpected;

/// Shorthand for `return rod::fail(ErrorCode::..., fmt::format(...))`.
inline tl::unexpected<Error> fail(ErrorCode code, std::string message) {
  return tl::unexpected<Error>(Error{code, std::move(message)});
}

/// Exit status for a CLI that stops on `error`: 2 for bad input, 1 for the environment.
inline int exit_status(const Error& error) {
  switch (error.code) {
    case ErrorCode::invalid_input:
    case ErrorCode::not_found:
    case ErrorCode::unsupported:
    case ErrorCode::limit_exceeded:
      return 2;
    case ErrorCode::io:
    case ErrorCode::internal:
      return 1;
  }
  return 1;
}

}  // namespace rod
