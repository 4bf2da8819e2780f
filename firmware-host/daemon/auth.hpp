#pragma once
// The control plane's bearer token: read from a file that the daemon's user owns and that only
// its group (the `toonstage` group operators join) may also read, and compared in constant time.
#include <filesystem>
#include <string>
#include <string_view>

#include "core/common/error.hpp"

namespace toonstage::host {

// The daemon's side. Reads the token from `file`. When the file is missing and `create` is set,
// writes a fresh random token there first, mode 0640, group the daemon's (so an operator in
// that group can run `toonstage take`/`params`). Refuses (kPermission) a file that another user
// owns, that others may access at all, that the group may write, or that a group other than the
// daemon's may read; refuses (kInvalidArgument) an empty or short token.
Status load_token(const std::filesystem::path& file, bool create, std::string* token);

// The CLI's side: an operator reads the daemon's token (as the daemon's user or through its
// group). Refuses (kPermission) what it cannot read, a symlink, and a token everyone may read
// (the daemon refuses that file too); kInvalidArgument as load_token.
Status read_client_token(const std::filesystem::path& file, std::string* token);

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
