#include <gtest/gtest.h>
#include <sys/stat.h>

#include <fstream>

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

TEST(Auth, TokenFileIsCreated0600AndReadBack) {
  test::TempDir dir;
  const auto f = dir.path() / "sub" / "token";
  std::string t1, t2;
  ASSERT_TRUE(load_token(f, true, &t1)) << "create";
  struct stat st {};
  ASSERT_EQ(::stat(f.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0600u);
  EXPECT_EQ(t1.size(), 48u);
  ASSERT_TRUE(load_token(f, true, &t2));
  EXPECT_EQ(t1, t2);
}

TEST(Auth, TokenFileReadableByOthersIsRefused) {
  test::TempDir dir;
  const auto f = dir.path() / "token";
  std::ofstream(f) << "0123456789abcdef0123\n";
  ::chmod(f.c_str(), 0644);
  std::string t;
  const Status s = load_token(f, false, &t);
  EXPECT_EQ(s.code(), Status::Code::kPermission);
  EXPECT_NE(s.message().find("0644"), std::string::npos) << s.message();
  ::chmod(f.c_str(), 0640);
  EXPECT_EQ(load_token(f, false, &t).code(), Status::Code::kPermission);
  ::chmod(f.c_str(), 0600);
  EXPECT_TRUE(load_token(f, false, &t));
  EXPECT_EQ(t, "0123456789abcdef0123");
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
