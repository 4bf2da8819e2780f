#pragma once
// The control plane's bearer token: read from a file that only the daemon's user may read, and
// compared in constant time.
#include <filesystem>
#include <string>
#include <string_view>

#include "core/common/error.hpp"

namespace toonstage::host {

// Reads the token from `file`. When the file is missing and `create` is set, writes a fresh
// random token there with mode 0600 first. Refuses (kPermission) a file that group or others can
// read or write, or that another user owns; refuses (kInvalidArgument) an empty or short token.
Status load_token(const std::filesystem::path& file, bool create, std::string* token);

// Constant-time equality: the time depends on the lengths only, never on where they differ.
bool constant_time_equal(std::string_view a, std::string_view b);

// Checks an "Authorization" header value ("Bearer TOKEN") against `token`.
bool bearer_matches(std::string_view header_value, std::string_view token);

// True for 127.0.0.0/8, ::1 and "localhost".
bool is_loopback_address(const std::string& host);

// Take names become folder names: [A-Za-z0-9._-], 1..64 chars, no leading '.', so "..",
// "a/b" and hidden names are refused.
bool is_safe_take_name(std::string_view name);

}  // namespace toonstage::host
