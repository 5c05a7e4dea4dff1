#include "gaintune/service/client.h"

#include <boost/asio/connect.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>

#include <chrono>

namespace gaintune::service {

namespace net = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
using tcp = net::ip::tcp;

namespace {

// Answers larger than this are refused (results with trajectories can be tens of MiB) [bytes].
constexpr std::uint64_t kMaxAnswerBytes = 1ull << 30;

struct Server {
  std::string host, port;
};

Server ParseServer(const std::string& url) {
  const std::string scheme = "http://";
  if (url.compare(0, scheme.size(), scheme) != 0)
    throw std::invalid_argument("--server " + url + ": must be http://host:port");
  std::string rest = url.substr(scheme.size());
  while (!rest.empty() && rest.back() == '/') rest.pop_back();
  if (rest.find('/') != std::string::npos) throw std::invalid_argument("--server " + url + ": must be http://host:port");
  Server s;
  if (!rest.empty() && rest[0] == '[') {
    const size_t close = rest.find(']');
    if (close == std::string::npos) throw std::invalid_argument("--server " + url + ": unclosed [");
    s.host = rest.substr(1, close - 1);
    s.port = close + 1 < rest.size() && rest[close + 1] == ':' ? rest.substr(close + 2) : "80";
  } else {
    const size_t colon = rest.rfind(':');
    s.host = colon == std::string::npos ? rest : rest.substr(0, colon);
    s.port = colon == std::string::npos ? "80" : rest.substr(colon + 1);
  }
  if (s.host.empty() || s.port.empty()) throw std::invalid_argument("--server " + url + ": must be http://host:port");
  return s;
}

}  // namespace

HttpResponse HttpCall(const std::string& server, const std::string& method, const std::string& target,
                      const std::string& body, const std::string& token,
                      const std::map<std::string, std::string>& headers, double timeout_s) {
  const Server s = ParseServer(server);
  try {
    net::io_context ioc;
    tcp::resolver resolver(ioc);
    beast::tcp_stream stream(ioc);
    const auto timeout = std::chrono::duration_cast<std::chrono::steady_clock::duration>(
        std::chrono::duration<double>(timeout_s));
    stream.expires_after(timeout);
    stream.connect(resolver.resolve(s.host, s.port));
    http::request<http::string_body> req{http::string_to_verb(method), target, 11};
    req.set(http::field::host, s.host + ":" + s.port);
    req.set(http::field::user_agent, "gaintune-client");
    if (!token.empty()) req.set(http::field::authorization, "Bearer " + token);
    for (const auto& [k, v] : headers) req.set(k, v);
    if (!body.empty() || method == "POST") {
      req.set(http::field::content_type, "application/json");
      req.body() = body;
    }
    req.keep_alive(false);
    req.prepare_payload();
    http::write(stream, req);
    beast::flat_buffer buffer;
    http::response_parser<http::string_body> parser;
    parser.body_limit(kMaxAnswerBytes);
    http::read(stream, buffer, parser);
    auto res = parser.release();
    HttpResponse out;
    out.status = static_cast<int>(res.result_int());
    out.content_type = std::string(res[http::field::content_type]);
    out.body = std::move(res.body());
    beast::error_code ec;
    stream.socket().shutdown(tcp::socket::shutdown_both, ec);
    return out;
  } catch (const boost::system::system_error& e) {
    throw ClientError("server " + server + ": " + method + " " + target + ": " + e.code().message());
  }
}

}  // namespace gaintune::service
