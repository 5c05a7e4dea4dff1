// A small blocking HTTP/1.1 client for the service (gaintune submit / fetch): one request per
// connection, to a server given as "http://host:port".
#pragma once

#include <map>
#include <stdexcept>
#include <string>

namespace gaintune::service {

struct HttpResponse {
  int status = 0;
  std::string content_type;
  std::string body;
};

// The server cannot be reached or the answer is not HTTP: the message names the server and why.
struct ClientError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// method "GET", "POST", "DELETE"; target "/api/v1/jobs"; token: sent as a bearer token when not
// empty. timeout_s bounds the whole exchange. Throws std::invalid_argument for a server URL that
// is not http://host:port, ClientError when the exchange fails.
HttpResponse HttpCall(const std::string& server, const std::string& method, const std::string& target,
                      const std::string& body = "", const std::string& token = "",
                      const std::map<std::string, std::string>& headers = {}, double timeout_s = 60);

}  // namespace gaintune::service
