#include "firmware-host/daemon/client.hpp"

#include <httplib.h>

namespace toonstage::host {

Status http_call(const std::string& url, const std::string& method, const std::string& path,
                 const std::string& body, const std::string& token, HttpReply* reply) {
  httplib::Client cli(url);
  if (!cli.is_valid()) return {Status::Code::kInvalidArgument, "bad daemon URL '" + url + "'"};
  cli.set_tcp_nodelay(true);
  cli.set_connection_timeout(3, 0);
  cli.set_read_timeout(10, 0);
  httplib::Headers headers;
  if (!token.empty()) headers.emplace("Authorization", "Bearer " + token);
  if (method != "GET" && method != "PUT" && method != "POST")
    return {Status::Code::kInvalidArgument, "method " + method};
  httplib::Result r = method == "GET"   ? cli.Get(path.c_str(), headers)
                      : method == "PUT" ? cli.Put(path.c_str(), headers, body, "application/json")
                                        : cli.Post(path.c_str(), headers, body, "application/json");
  if (!r) {
    return {Status::Code::kDisconnected,
            "cannot reach toonstaged at " + url + ": " + httplib::to_string(r.error())};
  }
  reply->status = r->status;
  reply->body = r->body;
  return Status::ok();
}

}  // namespace toonstage::host
