#include <grp.h>
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <vector>

#include "firmware-host/daemon/auth.hpp"
#include "tests/support/test_data.hpp"

using namespace toonstage;
using namespace toonstage::host;

TEST(Auth, ConstantTimeEqual) {
  EXPECT_TRUE(constant_time_equal("abc", "abc"));
  EXPECT_FALSE(constant_time_equal("abc", "abd"));
  EXPECT_FALSE(constant_time_equal("abc", "abcd"));
  EXPECT_FALSE(constant_time_equal("", "a"));
  EXPECT_TRUE(constant_time_equal("", ""));
}

TEST(Auth, BearerHeader) {
  EXPECT_TRUE(bearer_matches("Bearer s3cret-token-0123456", "s3cret-token-0123456"));
  EXPECT_TRUE(bearer_matches("bearer s3cret-token-0123456", "s3cret-token-0123456"));
  EXPECT_FALSE(bearer_matches("Bearer s3cret-token-012345", "s3cret-token-0123456"));
  EXPECT_FALSE(bearer_matches("Basic s3cret-token-0123456", "s3cret-token-0123456"));
  EXPECT_FALSE(bearer_matches("", "s3cret-token-0123456"));
  EXPECT_FALSE(bearer_matches("Bearer ", ""));  // an empty token never authorises
}

// 0640 and the daemon's group: an operator in the toonstage group can read it (issue 16).
TEST(Auth, TokenFileIsCreated0640ForTheDaemonsGroupAndReadBack) {
  test::TempDir dir;
  const auto f = dir.path() / "sub" / "token";
  std::string t1, t2;
  ASSERT_TRUE(load_token(f, true, &t1)) << "create";
  struct stat st {};
  ASSERT_EQ(::stat(f.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0640u);
  EXPECT_EQ(st.st_gid, ::getegid());
  EXPECT_EQ(t1.size(), 48u);
  ASSERT_TRUE(load_token(f, true, &t2));
  EXPECT_EQ(t1, t2);
  ASSERT_TRUE(read_client_token(f, &t2));
  EXPECT_EQ(t1, t2);
}

TEST(Auth, TokenFileOpenToOthersOrAForeignGroupIsRefused) {
  test::TempDir dir;
  const auto f = dir.path() / "token";
  std::ofstream(f) << "0123456789abcdef0123\n";
  std::string t;
  for (const mode_t bad : {0644, 0604, 0660, 0650, 0602}) {
    ::chmod(f.c_str(), bad);
    const Status s = load_token(f, false, &t);
    EXPECT_EQ(s.code(), Status::Code::kPermission) << std::oct << bad;
    char m[8];
    std::snprintf(m, sizeof m, "%04o", static_cast<unsigned>(bad));
    EXPECT_NE(s.message().find(m), std::string::npos) << s.message();
  }
  ::chmod(f.c_str(), 0644);
  EXPECT_EQ(read_client_token(f, &t).code(), Status::Code::kPermission) << "no secret";
  for (const mode_t good : {0600, 0640, 0400, 0440}) {
    ::chmod(f.c_str(), good);
    t.clear();
    EXPECT_TRUE(load_token(f, false, &t)) << std::oct << good;
    EXPECT_EQ(t, "0123456789abcdef0123");
  }
  // Group-readable for a group that is not the daemon's: refused (only as root can we chgrp).
  if (::geteuid() == 0 && ::chown(f.c_str(), 0, ::getegid() + 4243) == 0) {
    ::chmod(f.c_str(), 0640);
    const Status s = load_token(f, false, &t);
    EXPECT_EQ(s.code(), Status::Code::kPermission);
    EXPECT_NE(s.message().find("not the daemon's group"), std::string::npos) << s.message();
    ::chmod(f.c_str(), 0600);
    EXPECT_TRUE(load_token(f, false, &t)) << "the group has no access: fine";
  }
}

// The operator's side, as the CLI runs it: another user in the daemon's group reads the token the
// daemon made; a user outside the group cannot, and hears why.
TEST(Auth, AnOperatorInTheDaemonsGroupReadsTheToken) {
  if (::geteuid() != 0) GTEST_SKIP() << "needs root to act as the daemon's user and an operator";
  constexpr uid_t kDaemonUid = 4242, kOperatorUid = 4245;
  constexpr gid_t kDaemonGid = 4243, kOperatorGid = 4244;
  // Under the system's temp folder, not the build tree: the other users must be able to reach
  // it, and a checkout may sit below a folder only root can enter (mktemp -d is 0700).
  std::string tmpl = (std::filesystem::temp_directory_path() / "toonstage-auth-XXXXXX").string();
  ASSERT_NE(::mkdtemp(tmpl.data()), nullptr);
  struct Remove {
    std::filesystem::path p;
    ~Remove() { std::filesystem::remove_all(p); }
  } dir{tmpl};
  ASSERT_EQ(::chmod(dir.p.c_str(), 0755), 0);
  const auto state = dir.p / "state";  // as StateDirectory=toonstage, mode 0750
  std::filesystem::create_directory(state);
  ASSERT_EQ(::chown(state.c_str(), kDaemonUid, kDaemonGid), 0);
  ASSERT_EQ(::chmod(state.c_str(), 0750), 0);
  const auto f = state / "token";
  // The daemon (its user and group) creates the token.
  auto run_as = [&](uid_t uid, gid_t gid, std::vector<gid_t> groups, auto body) {
    const pid_t pid = ::fork();
    if (pid == 0) {
      if (::setgroups(groups.size(), groups.data()) != 0 || ::setgid(gid) != 0 ||
          ::setuid(uid) != 0)
        ::_exit(99);
      ::_exit(body());
    }
    int status = 0;
    ::waitpid(pid, &status, 0);
    return WIFEXITED(status) ? WEXITSTATUS(status) : 98;
  };
  ASSERT_EQ(run_as(kDaemonUid, kDaemonGid, {},
                   [&] {
                     std::string t;
                     return load_token(f, true, &t) ? 0 : 1;
                   }),
            0);
  std::string want;
  ASSERT_TRUE(read_client_token(f, &want));
  EXPECT_EQ(run_as(kDaemonUid, kDaemonGid, {},
                   [&] {
                     std::string t;
                     return load_token(f, false, &t) && t == want ? 0 : 1;
                   }),
            0)
      << "the daemon accepts the file it made";
  EXPECT_EQ(run_as(kOperatorUid, kOperatorGid, {kDaemonGid},
                   [&] {
                     std::string t;
                     return read_client_token(f, &t) && t == want ? 0 : 1;
                   }),
            0)
      << "an operator in the daemon's group reads the token";
  EXPECT_EQ(run_as(kOperatorUid, kOperatorGid, {},
                   [&] {
                     std::string t;
                     return read_client_token(f, &t).code() == Status::Code::kPermission ? 0 : 1;
                   }),
            0)
      << "a user outside the group cannot";
}

TEST(Auth, BadTokenFiles) {
  test::TempDir dir;
  std::string t;
  EXPECT_EQ(load_token(dir.path() / "missing", false, &t).code(), Status::Code::kNotFound);
  const auto shortf = dir.path() / "short";
  std::ofstream(shortf) << "abc\n";
  ::chmod(shortf.c_str(), 0600);
  EXPECT_EQ(load_token(shortf, false, &t).code(), Status::Code::kInvalidArgument);
  const auto spaced = dir.path() / "spaced";
  std::ofstream(spaced) << "0123456789 abcdef0123\n";
  ::chmod(spaced.c_str(), 0600);
  EXPECT_EQ(load_token(spaced, false, &t).code(), Status::Code::kInvalidArgument);
  const auto link = dir.path() / "link";
  std::filesystem::create_symlink(spaced, link);
  EXPECT_EQ(load_token(link, false, &t).code(), Status::Code::kPermission);
  EXPECT_EQ(load_token(dir.path(), false, &t).code(), Status::Code::kPermission);
}

TEST(Auth, TakeNamesCannotTraverse) {
  EXPECT_TRUE(is_safe_take_name("take-01_a.b"));
  for (const char* bad : {"", "..", ".", "../x", "a/b", ".hidden", "a b", "a\\b", "x\n", "é"}) {
    EXPECT_FALSE(is_safe_take_name(bad)) << bad;
  }
  EXPECT_FALSE(is_safe_take_name(std::string(65, 'a')));
}

TEST(Auth, Loopback) {
  EXPECT_TRUE(is_loopback_address("127.0.0.1"));
  EXPECT_TRUE(is_loopback_address("127.1.2.3"));
  EXPECT_TRUE(is_loopback_address("::1"));
  EXPECT_TRUE(is_loopback_address("localhost"));
  EXPECT_FALSE(is_loopback_address("0.0.0.0"));
  EXPECT_FALSE(is_loopback_address("192.168.1.2"));
  EXPECT_FALSE(is_loopback_address("127.evil.example"));  // a host name, not an address
  EXPECT_FALSE(is_loopback_address("::"));
}
