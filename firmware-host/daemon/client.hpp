#pragma once
// A small HTTP client for the CLI's daemon commands (status, params, take).
#include <string>

#include "core/common/error.hpp"

namespace toonstage::host {

struct HttpReply {
  int status = 0;
  std::string body;
};

// `url` is "http://HOST:PORT". `token` empty = no Authorization header.
Status http_call(const std::string& url, const std::string& method, const std::string& path,
                 const std::string& body, const std::string& token, HttpReply* reply);

}  // namespace toonstage::host
