#include "core/common/error.hpp"

#include <utility>

namespace toonstage {

ParseError::ParseError(std::string file, AtLine where, const std::string& message)
    : Error(file + ":" + std::to_string(where.line) + ": " + message),
      file_(std::move(file)),
      detail_(message),
      line_(where.line) {}

ParseError::ParseError(std::string file, AtByte where, const std::string& message)
    : Error(file + ": byte " + std::to_string(where.offset) + ": " + message),
      file_(std::move(file)),
      detail_(message),
      offset_(where.offset) {}

ParseError::ParseError(std::string file, const std::string& message)
    : Error(file + ": " + message), file_(std::move(file)), detail_(message) {}

ConfigError::ConfigError(std::string file, std::size_t line, std::string key,
                         const std::string& message)
    : Error(file + ":" + std::to_string(line) + ": key '" + key + "': " + message),
      file_(std::move(file)),
      line_(line),
      key_(std::move(key)) {}

const char* to_string(Status::Code code) {
  switch (code) {
    case Status::Code::kOk: return "ok";
    case Status::Code::kNotFound: return "not found";
    case Status::Code::kInvalidArgument: return "invalid argument";
    case Status::Code::kIo: return "i/o error";
    case Status::Code::kTimeout: return "timeout";
    case Status::Code::kDisconnected: return "disconnected";
    case Status::Code::kUnsupported: return "unsupported";
    case Status::Code::kPermission: return "permission denied";
    case Status::Code::kBusy: return "busy";
    case Status::Code::kInternal: return "internal error";
  }
  return "unknown";
}

std::string Status::to_string() const {
  if (is_ok()) return "ok";
  return std::string(toonstage::to_string(code_)) + ": " + message_;
}

}  // namespace toonstage
