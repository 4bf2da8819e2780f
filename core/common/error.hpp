#pragma once
// Error types shared by every layer.
//
// Core parsers throw ParseError (file + line, or file + byte offset) and never let an exception
// cross a thread or a driver callback: drivers and the daemon report errors as values (Status).
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>

namespace toonstage {

// Base of every error toonstage throws on purpose.
class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// A malformed input file. what() reads "FILE:LINE: message" or "FILE: byte N: message".
class ParseError : public Error {
 public:
  struct AtLine {
    std::size_t line;
  };
  struct AtByte {
    std::uint64_t offset;
  };
  ParseError(std::string file, AtLine where, const std::string& message);
  ParseError(std::string file, AtByte where, const std::string& message);
  ParseError(std::string file, const std::string& message);

  const std::string& file() const { return file_; }
  std::optional<std::size_t> line() const { return line_; }
  std::optional<std::uint64_t> byte_offset() const { return offset_; }
  // The message without the location prefix.
  const std::string& detail() const { return detail_; }

 private:
  std::string file_;
  std::string detail_;
  std::optional<std::size_t> line_;
  std::optional<std::uint64_t> offset_;
};

// A bad configuration value. what() reads "FILE:LINE: key 'a.b.c': message".
class ConfigError : public Error {
 public:
  ConfigError(std::string file, std::size_t line, std::string key, const std::string& message);
  const std::string& file() const { return file_; }
  std::size_t line() const { return line_; }
  const std::string& key() const { return key_; }

 private:
  std::string file_;
  std::size_t line_;
  std::string key_;
};

// Result of an operation at a device or daemon boundary: ok, or an error code and message.
// (std::expected is C++23; this is the small part of it the drivers need.)
class Status {
 public:
  enum class Code { kOk, kNotFound, kInvalidArgument, kIo, kTimeout, kDisconnected, kUnsupported,
                    kPermission, kBusy, kInternal };
  Status() = default;
  Status(Code code, std::string message) : code_(code), message_(std::move(message)) {}
  static Status ok() { return {}; }
  bool is_ok() const { return code_ == Code::kOk; }
  explicit operator bool() const { return is_ok(); }
  Code code() const { return code_; }
  const std::string& message() const { return message_; }
  std::string to_string() const;

 private:
  Code code_ = Code::kOk;
  std::string message_;
};

const char* to_string(Status::Code code);

}  // namespace toonstage
