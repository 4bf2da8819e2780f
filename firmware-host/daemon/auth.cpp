#include "firmware-host/daemon/auth.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <sys/random.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace toonstage::host {

bool constant_time_equal(std::string_view a, std::string_view b) {
  // Walk the longer length so the loop's duration does not reveal a matching prefix.
  const std::size_t n = std::max(a.size(), b.size());
  volatile unsigned char diff = static_cast<unsigned char>(a.size() != b.size());
  for (std::size_t i = 0; i < n; ++i) {
    const unsigned char x = i < a.size() ? static_cast<unsigned char>(a[i]) : 0;
    const unsigned char y = i < b.size() ? static_cast<unsigned char>(b[i]) : 0;
    diff = static_cast<unsigned char>(diff | (x ^ y));
  }
  return diff == 0;
}

bool bearer_matches(std::string_view header_value, std::string_view token) {
  constexpr std::string_view kScheme = "Bearer ";
  if (token.empty() || header_value.size() < kScheme.size()) return false;
  for (std::size_t i = 0; i < kScheme.size(); ++i) {
    if (std::tolower(static_cast<unsigned char>(header_value[i])) !=
        std::tolower(static_cast<unsigned char>(kScheme[i])))
      return false;
  }
  return constant_time_equal(header_value.substr(kScheme.size()), token);
}

bool is_loopback_address(const std::string& host) {
  if (host == "localhost") return true;
  // Parse the address rather than match a prefix: "127.evil.example" is a host name, not 127/8.
  in_addr v4{};
  if (inet_pton(AF_INET, host.c_str(), &v4) == 1) return (ntohl(v4.s_addr) >> 24) == 127;
  in6_addr v6{};
  if (inet_pton(AF_INET6, host.c_str(), &v6) == 1) return IN6_IS_ADDR_LOOPBACK(&v6);
  return false;
}

bool is_safe_take_name(std::string_view name) {
  if (name.empty() || name.size() > 64 || name[0] == '.') return false;
  for (char c : name) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                    c == '.' || c == '_' || c == '-';
    if (!ok) return false;
  }
  return true;
}

namespace {

Status errno_status(const std::string& what, const std::filesystem::path& p) {
  return {Status::Code::kIo, what + " " + p.string() + ": " + std::strerror(errno)};
}

Status create_token_file(const std::filesystem::path& file) {
  unsigned char raw[24];
  std::size_t got = 0;
  while (got < sizeof raw) {
    const ssize_t n = getrandom(raw + got, sizeof raw - got, 0);
    if (n < 0) {
      if (errno == EINTR) continue;
      return errno_status("getrandom for", file);
    }
    got += static_cast<std::size_t>(n);
  }
  static const char* hex = "0123456789abcdef";
  std::string token;
  for (unsigned char b : raw) {
    token += hex[b >> 4];
    token += hex[b & 15];
  }
  token += '\n';
  std::error_code ec;
  if (file.has_parent_path()) std::filesystem::create_directories(file.parent_path(), ec);
  // O_EXCL: never follow or clobber something that appeared meanwhile. 0640 and the daemon's own
  // group (the toonstage group of the unit): operators in that group may read it, no one else.
  const int fd = ::open(file.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC | O_NOFOLLOW, 0640);
  if (fd < 0) return errno_status("cannot create token file", file);
  const ssize_t w = ::write(fd, token.data(), token.size());
  // The umask may have taken the group's read bit. (The group is the daemon's unless the folder
  // is set-gid; load_token then refuses the file, and no chown is tried: the unit filters it.)
  const bool ok =
      w == static_cast<ssize_t>(token.size()) && ::fchmod(fd, 0640) == 0 && ::fsync(fd) == 0;
  ::close(fd);
  if (!ok) return errno_status("cannot write token file", file);
  return Status::ok();
}

}  // namespace

namespace {

std::string mode_text(mode_t m) {
  char mode[8];
  std::snprintf(mode, sizeof mode, "%04o", static_cast<unsigned>(m & 07777));
  return mode;
}

// Reads and checks the token from an open file.
Status read_token_fd(int fd, const std::filesystem::path& file, std::string* token) {
  char buf[512];
  const ssize_t n = ::read(fd, buf, sizeof buf);
  if (n < 0) return errno_status("cannot read token file", file);
  std::string t(buf, static_cast<std::size_t>(n));
  while (!t.empty() && (t.back() == '\n' || t.back() == '\r' || t.back() == ' ')) t.pop_back();
  if (t.size() < 16 || t.size() >= sizeof buf - 1) {
    return {Status::Code::kInvalidArgument,
            "token file " + file.string() + " must hold one token of 16 to 500 characters"};
  }
  for (char c : t) {
    if (c <= ' ' || c > '~') {
      return {Status::Code::kInvalidArgument,
              "token file " + file.string() + ": the token must be printable ASCII, no spaces"};
    }
  }
  *token = std::move(t);
  return Status::ok();
}

Status not_regular(const std::filesystem::path& file) {
  return {Status::Code::kPermission, "token file " + file.string() + " is not a regular file"};
}

}  // namespace

Status load_token(const std::filesystem::path& file, bool create, std::string* token) {
  struct stat st {};
  if (::lstat(file.c_str(), &st) != 0) {
    if (errno == ENOENT && create) {
      if (Status s = create_token_file(file); !s) return s;
      if (::lstat(file.c_str(), &st) != 0) return errno_status("cannot stat", file);
    } else {
      return {Status::Code::kNotFound, "token file " + file.string() + ": " + std::strerror(errno)};
    }
  }
  if (!S_ISREG(st.st_mode)) return not_regular(file);
  // Others: nothing. The group: read at most, and only the daemon's own group (the operators'
  // toonstage group); a group that may write could replace the token.
  if ((st.st_mode & 037) != 0) {
    return {Status::Code::kPermission,
            "token file " + file.string() + " has mode " + mode_text(st.st_mode) +
                ": others must have no access and the group read access at most (chmod 640)"};
  }
  if ((st.st_mode & 040) != 0 && st.st_gid != ::getegid()) {
    return {Status::Code::kPermission,
            "token file " + file.string() + " is readable by gid " + std::to_string(st.st_gid) +
                ", not the daemon's group (gid " + std::to_string(::getegid()) +
                "): chgrp it to that group or chmod 600"};
  }
  if (st.st_uid != ::geteuid()) {
    return {Status::Code::kPermission,
            "token file " + file.string() + " is owned by uid " + std::to_string(st.st_uid) +
                ", not by the daemon's user (uid " + std::to_string(::geteuid()) + ")"};
  }
  const int fd = ::open(file.c_str(), O_RDONLY | O_CLOEXEC | O_NOFOLLOW);
  if (fd < 0) return errno_status("cannot open token file", file);
  const Status s = read_token_fd(fd, file, token);
  ::close(fd);
  return s;
}

Status read_client_token(const std::filesystem::path& file, std::string* token) {
  const int fd = ::open(file.c_str(), O_RDONLY | O_CLOEXEC | O_NOFOLLOW);
  if (fd < 0) {
    if (errno == ENOENT)
      return {Status::Code::kNotFound, "token file " + file.string() + ": " + std::strerror(errno)};
    if (errno == EACCES)
      return {Status::Code::kPermission,
              "cannot read token file " + file.string() +
                  ": only the daemon's user and its group (toonstage) may; ask for the group"};
    if (errno == ELOOP) return not_regular(file);
    return errno_status("cannot open token file", file);
  }
  struct stat st {};
  Status s = Status::ok();
  if (::fstat(fd, &st) != 0) {
    s = errno_status("cannot stat", file);
  } else if (!S_ISREG(st.st_mode)) {
    s = not_regular(file);
  } else if ((st.st_mode & 007) != 0) {  // the daemon refuses it too
    s = {Status::Code::kPermission, "token file " + file.string() + " has mode " +
                                        mode_text(st.st_mode) +
                                        ": everyone may read it, so it is no secret (chmod 640)"};
  } else {
    s = read_token_fd(fd, file, token);
  }
  ::close(fd);
  return s;
}

}  // namespace toonstage::host
