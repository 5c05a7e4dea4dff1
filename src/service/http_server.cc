// The HTTP/1.1 side of gaintune serve on Boost.Beast (after the advanced_server example of
// Boost 1.74): one session per connection with keep-alive, a read timeout on every request
// (slowloris), header and body limits read from the header before the body is accepted
// ("Expect: 100-continue" answered), a cap on open connections, JSON errors for every refusal,
// and a stop on SIGTERM / SIGINT that checkpoints and re-queues the running jobs.
#include <boost/asio/dispatch.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/signal_set.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/asio/strand.hpp>
#include <boost/asio/write.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <sstream>
#include <thread>
#include <unistd.h>

#include <nlohmann/json.hpp>

#include "gaintune/service/server.h"
#include "gaintune/store/postgres.h"
#include "gaintune/store/store.h"
#include "service/api.h"
#include "service/job_runner.h"
#include "service/metrics.h"

namespace gaintune::service {

namespace net = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
using tcp = net::ip::tcp;
using Clock = std::chrono::steady_clock;

namespace {

// A long poll looks at the store this often [ms].
constexpr int kPollPeriod_ms = 100;
// Writing an answer may take at most this long [s].
constexpr int kWriteTimeout_s = 60;

struct ServerContext {
  Api& api;
  Metrics& metrics;
  const ServerOptions& options;
  std::atomic<int> connections{0};
};

std::chrono::steady_clock::duration Seconds(double s) {
  return std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(s));
}

class Session : public std::enable_shared_from_this<Session> {
 public:
  Session(tcp::socket socket, ServerContext& ctx, bool over_limit)
      : stream_(std::move(socket)), timer_(stream_.get_executor()), ctx_(ctx), over_limit_(over_limit) {
    ++ctx_.connections;
  }
  ~Session() { --ctx_.connections; }

  void Run() {
    net::dispatch(stream_.get_executor(), [self = shared_from_this()]() {
      if (self->over_limit_) {
        self->keep_alive_ = false;
        self->SendError(503, "too many open connections (limit " + std::to_string(self->ctx_.options.max_connections) + ")");
        return;
      }
      self->ReadHeader();
    });
  }

 private:
  void ReadHeader() {
    parser_.emplace();
    parser_->header_limit(static_cast<std::uint32_t>(ctx_.options.max_header_bytes));
    parser_->body_limit(ctx_.options.max_body_bytes);
    stream_.expires_after(Seconds(ctx_.options.read_timeout_s));
    http::async_read_header(stream_, buffer_, *parser_,
                            [self = shared_from_this()](beast::error_code ec, std::size_t) { self->OnHeader(ec); });
  }

  // Refusals read from the header alone, before the body is accepted.
  void OnHeader(beast::error_code ec) {
    if (ec) return OnReadError(ec);
    t0_ = Clock::now();
    auto& req = parser_->get();
    version_ = req.version();
    keep_alive_ = req.keep_alive();
    method_ = std::string(req.method_string());
    target_ = std::string(req.target());
    const auto length = parser_->content_length();
    if (length && *length > ctx_.options.max_body_bytes) {
      keep_alive_ = false;
      return SendError(413, "the request body of " + std::to_string(*length) + " bytes is over the limit of " +
                                std::to_string(ctx_.options.max_body_bytes) + " bytes");
    }
    if (beast::iequals(req[http::field::expect], "100-continue")) {
      static const char kContinue[] = "HTTP/1.1 100 Continue\r\n\r\n";
      net::async_write(stream_, net::buffer(kContinue, sizeof kContinue - 1),
                       [self = shared_from_this()](beast::error_code wec, std::size_t) {
                         if (wec) return self->Close();
                         self->ReadBody();
                       });
      return;
    }
    ReadBody();
  }

  void ReadBody() {
    http::async_read(stream_, buffer_, *parser_,
                     [self = shared_from_this()](beast::error_code ec, std::size_t) { self->OnRead(ec); });
  }

  void OnReadError(beast::error_code ec) {
    if (ec == http::error::end_of_stream || ec == net::error::eof || ec == net::error::connection_reset ||
        ec == net::error::operation_aborted)
      return Close();
    if (ec == beast::error::timeout) {
      // A request that did not arrive whole in time (slowloris); an idle keep-alive connection
      // is simply closed.
      if (buffer_.size() == 0 && !parser_->got_some()) return Close();
      keep_alive_ = false;
      if (method_.empty()) method_ = "-";
      return SendError(408, "the request did not arrive within " + std::to_string(ctx_.options.read_timeout_s) + " s");
    }
    keep_alive_ = false;
    if (method_.empty()) method_ = "-";
    if (ec == http::error::body_limit)
      return SendError(413, "the request body is over the limit of " + std::to_string(ctx_.options.max_body_bytes) +
                                " bytes");
    if (ec == http::error::header_limit)
      return SendError(431, "the request header is over the limit of " + std::to_string(ctx_.options.max_header_bytes) +
                                " bytes");
    if (ec.category() == beast::error_code(http::error::bad_method).category())
      return SendError(400, "malformed HTTP request: " + ec.message());
    Close();
  }

  void OnRead(beast::error_code ec) {
    if (ec) return OnReadError(ec);
    auto req = parser_->release();
    request_ = ApiRequest{};
    request_.method = method_;
    request_.target = target_;
    for (const auto& f : req) {
      std::string name(f.name_string());
      for (auto& c : name) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
      request_.headers[name] = std::string(f.value());
    }
    request_.body = std::move(req.body());
    Dispatch();
  }

  void Dispatch() {
    ApiResponse r = ctx_.api.Handle(request_);
    if (r.poll) {
      request_.poll_until = r.poll_until;
      timer_.expires_after(std::chrono::milliseconds(kPollPeriod_ms));
      timer_.async_wait([self = shared_from_this()](beast::error_code ec) {
        if (ec) return self->Close();
        self->Dispatch();
      });
      return;
    }
    Send(std::move(r));
  }

  void SendError(int status, const std::string& message) {
    ApiResponse r;
    r.status = status;
    r.body = nlohmann::json{{"error", message}}.dump();
    Send(std::move(r));
  }

  void Send(ApiResponse r) {
    auto res = std::make_shared<http::response<http::string_body>>();
    res->version(version_ ? version_ : 11);
    res->result(static_cast<unsigned>(r.status));
    res->set(http::field::server, "gaintune");
    res->set(http::field::content_type, r.content_type);
    res->set("X-Content-Type-Options", "nosniff");
    for (const auto& [k, v] : r.headers) res->set(k, v);
    res->keep_alive(keep_alive_);
    res->body() = std::move(r.body);
    res->prepare_payload();
    const int status = r.status;
    const double seconds = std::chrono::duration<double>(Clock::now() - t0_).count();
    ctx_.metrics.ObserveRequest(status, seconds);
    if (ctx_.options.log_requests) {
      char ms[32];
      std::snprintf(ms, sizeof ms, "%.1f", seconds * 1000);
      LogLine(method_ + " " + target_ + " " + std::to_string(status) + " " + std::to_string(res->body().size()) +
              " bytes " + ms + " ms");
    }
    stream_.expires_after(std::chrono::seconds(kWriteTimeout_s));
    http::async_write(stream_, *res, [self = shared_from_this(), res](beast::error_code ec, std::size_t) {
      if (ec || !self->keep_alive_) return self->Close();
      self->method_.clear();
      self->ReadHeader();
    });
  }

  void Close() {
    beast::error_code ec;
    stream_.socket().shutdown(tcp::socket::shutdown_send, ec);
    stream_.socket().close(ec);
  }

  beast::tcp_stream stream_;
  net::steady_timer timer_;
  beast::flat_buffer buffer_;
  std::optional<http::request_parser<http::string_body>> parser_;
  ServerContext& ctx_;
  bool over_limit_;
  ApiRequest request_;
  Clock::time_point t0_ = Clock::now();
  unsigned version_ = 11;
  bool keep_alive_ = true;
  std::string method_, target_;
};

class Listener : public std::enable_shared_from_this<Listener> {
 public:
  Listener(net::io_context& ioc, tcp::acceptor& acceptor, ServerContext& ctx) : ioc_(ioc), acceptor_(acceptor), ctx_(ctx) {}
  void Accept() {
    acceptor_.async_accept(net::make_strand(ioc_), [self = shared_from_this()](beast::error_code ec, tcp::socket s) {
      if (ec == net::error::operation_aborted || !self->acceptor_.is_open()) return;
      if (!ec) {
        const bool over = self->ctx_.connections.load() >= self->ctx_.options.max_connections;
        std::make_shared<Session>(std::move(s), self->ctx_, over)->Run();
      }
      self->Accept();
    });
  }

 private:
  net::io_context& ioc_;
  tcp::acceptor& acceptor_;
  ServerContext& ctx_;
};

// "host:port" or "[v6]:port".
std::pair<std::string, unsigned short> SplitListen(const std::string& listen) {
  std::string host, port;
  if (!listen.empty() && listen[0] == '[') {
    const size_t close = listen.find(']');
    if (close == std::string::npos || close + 1 >= listen.size() || listen[close + 1] != ':')
      throw std::invalid_argument("--listen " + listen + ": must be host:port or [v6 address]:port");
    host = listen.substr(1, close - 1);
    port = listen.substr(close + 2);
  } else {
    const size_t colon = listen.rfind(':');
    if (colon == std::string::npos || colon == 0)
      throw std::invalid_argument("--listen " + listen + ": must be host:port (e.g. 127.0.0.1:8080)");
    host = listen.substr(0, colon);
    port = listen.substr(colon + 1);
  }
  char* end = nullptr;
  const long p = std::strtol(port.c_str(), &end, 10);
  if (port.empty() || *end || p < 0 || p > 65535)
    throw std::invalid_argument("--listen " + listen + ": port '" + port + "' must be 0..65535");
  return {host, static_cast<unsigned short>(p)};
}

std::string ReadToken(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::invalid_argument("--token-file " + path + ": cannot be read");
  std::string token;
  std::getline(in, token);
  while (!token.empty() && (token.back() == '\r' || token.back() == ' ' || token.back() == '\t')) token.pop_back();
  if (token.size() < 16)
    throw std::invalid_argument("--token-file " + path + ": the token (first line) must have at least 16 characters");
  return token;
}

}  // namespace

void ServerOptions::Validate() const {
  const auto fail = [](const std::string& field, const std::string& value, const std::string& rule) {
    throw std::invalid_argument("ServerOptions::" + field + " = " + value + " must be " + rule);
  };
  if (data_dir.empty()) fail("data_dir", "\"\"", "a folder");
  if (workers < 0) fail("workers", std::to_string(workers), ">= 0");
  if (max_body_bytes < 1024) fail("max_body_bytes", std::to_string(max_body_bytes), ">= 1024");
  if (max_header_bytes < 1024) fail("max_header_bytes", std::to_string(max_header_bytes), ">= 1024");
  if (max_connections < 1) fail("max_connections", std::to_string(max_connections), ">= 1");
  if (!(read_timeout_s > 0)) fail("read_timeout_s", std::to_string(read_timeout_s), "> 0");
  if (!(max_job_wall_time_s > 0)) fail("max_job_wall_time_s", std::to_string(max_job_wall_time_s), "> 0");
  if (max_evaluations < 1) fail("max_evaluations", std::to_string(max_evaluations), ">= 1");
  if (!(max_wait_s >= 0)) fail("max_wait_s", std::to_string(max_wait_s), ">= 0");
  if (!(checkpoint_interval_s >= 0)) fail("checkpoint_interval_s", std::to_string(checkpoint_interval_s), ">= 0");
  if (io_threads < 1) fail("io_threads", std::to_string(io_threads), ">= 1");
  if (!store.empty() && !(store.rfind("sqlite:", 0) == 0 && store.size() > 7) &&
      store.rfind("postgresql://", 0) != 0 && store.rfind("postgres://", 0) != 0)
    fail("store", store, "sqlite:PATH or a PostgreSQL URI postgresql://user@host:port/db");
  SplitListen(listen);
}

int RunServer(const ServerOptions& options) {
  options.Validate();
  const auto [host, port] = SplitListen(options.listen);
  const std::string token = options.token_file.empty() ? "" : ReadToken(options.token_file);

  beast::error_code ec;
  tcp::resolver::results_type endpoints;
  {
    net::io_context resolver_ioc;
    tcp::resolver resolver(resolver_ioc);
    endpoints = resolver.resolve(host, std::to_string(port), ec);
  }
  if (ec || endpoints.empty())
    throw std::invalid_argument("--listen " + options.listen + ": cannot resolve " + host + ": " + ec.message());
  const tcp::endpoint endpoint = endpoints.begin()->endpoint();
  if (!endpoint.address().is_loopback() && token.empty())
    throw std::invalid_argument("--listen " + options.listen + ": " + endpoint.address().to_string() +
                                " is not a loopback address; a server reachable from other machines needs --token-file");

  namespace fs = std::filesystem;
  std::error_code fec;
  fs::create_directories(options.data_dir, fec);
  if (!fs::is_directory(options.data_dir))
    throw std::runtime_error("--data " + options.data_dir + ": not a folder that can be made" +
                             (fec ? " (" + fec.message() + ")" : std::string()));
  const std::string scratch_root = options.data_dir + "/tmp";
  fs::remove_all(scratch_root, fec);  // scratch files of a previous process
  fs::create_directories(scratch_root, fec);
  if (fec || access(options.data_dir.c_str(), W_OK) != 0)
    throw std::runtime_error("--data " + options.data_dir + ": cannot be written");
  std::unique_ptr<store::Store> store;
  try {
    if (options.store.empty()) {
      store = store::OpenSqliteStore(options.data_dir + "/gaintune.db");
    } else if (options.store.rfind("sqlite:", 0) == 0) {
      store = store::OpenSqliteStore(options.store.substr(7));
    } else {
      store = store::OpenPostgresStore(options.store);
    }
  } catch (const store::StoreError& e) {
    throw std::runtime_error(std::string("--store: ") + e.what());
  }

  Metrics metrics;
  JobRunner runner(*store, options, metrics, scratch_root);
  Api api(*store, runner, metrics, options, token, scratch_root);
  ServerContext ctx{api, metrics, options};
  // Declared after what the sessions refer to, so that sessions still queued in it go first.
  net::io_context ioc{options.io_threads};

  tcp::acceptor acceptor(ioc);
  acceptor.open(endpoint.protocol(), ec);
  if (!ec) acceptor.set_option(net::socket_base::reuse_address(true), ec);
  if (!ec) acceptor.bind(endpoint, ec);
  if (!ec) acceptor.listen(net::socket_base::max_listen_connections, ec);
  if (ec) throw std::runtime_error("--listen " + options.listen + ": " + ec.message());
  const tcp::endpoint bound = acceptor.local_endpoint();

  runner.Start();
  std::make_shared<Listener>(ioc, acceptor, ctx)->Accept();
  net::signal_set signals(ioc, SIGINT, SIGTERM);
  signals.async_wait([&](beast::error_code, int sig) {
    LogLine(std::string("gaintune serve: ") + (sig == SIGINT ? "SIGINT" : "SIGTERM") +
            ": stopping (running jobs are checkpointed and re-queued)");
    beast::error_code cec;
    acceptor.close(cec);
    ioc.stop();
  });
  const std::string host_text =
      bound.address().is_v6() ? "[" + bound.address().to_string() + "]" : bound.address().to_string();
  LogLine("gaintune serve: listening on http://" + host_text + ":" + std::to_string(bound.port()) + " (data " +
          options.data_dir + ", " + std::to_string(runner.workers()) + " workers" + (token.empty() ? "" : ", token") + ")");

  std::vector<std::thread> threads;
  for (int i = 1; i < options.io_threads; ++i) threads.emplace_back([&ioc]() { ioc.run(); });
  ioc.run();
  for (auto& t : threads) t.join();
  runner.Stop();
  LogLine("gaintune serve: stopped");
  return 0;
}

}  // namespace gaintune::service
