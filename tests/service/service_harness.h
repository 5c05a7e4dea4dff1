// Test harness of the service tests: `gaintune serve` as a real child process on a free loopback
// port (it prints the port it bound), and a plain-socket HTTP/1.1 client that is independent of
// the server's own code (no Beast): one request per connection, the target sent as given.
#pragma once

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

namespace gaintune::testing {

struct Http {
  int status = 0;
  std::map<std::string, std::string> headers;  // lower-case names
  std::string body;
  nlohmann::json Json() const { return nlohmann::json::parse(body); }
};

// Sends raw bytes and reads the answer until the server closes (Connection: close).
inline Http RawHttp(int port, const std::string& bytes) {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<uint16_t>(port));
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
    close(fd);
    throw std::runtime_error("cannot connect to port " + std::to_string(port));
  }
  timeval tv{60, 0};
  setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  size_t sent = 0;
  while (sent < bytes.size()) {
    const ssize_t n = send(fd, bytes.data() + sent, bytes.size() - sent, MSG_NOSIGNAL);
    if (n <= 0) break;  // the server may answer (413) and close before the whole body is sent
    sent += static_cast<size_t>(n);
  }
  std::string in;
  char buf[65536];
  for (;;) {
    const ssize_t n = recv(fd, buf, sizeof buf, 0);
    if (n <= 0) break;
    in.append(buf, static_cast<size_t>(n));
  }
  close(fd);
  Http h;
  const size_t end = in.find("\r\n\r\n");
  if (end == std::string::npos) return h;  // status 0: no answer
  const std::string head = in.substr(0, end);
  h.status = std::atoi(head.substr(head.find(' ') + 1, 3).c_str());
  size_t pos = head.find("\r\n");
  while (pos != std::string::npos && pos < head.size()) {
    const size_t next = head.find("\r\n", pos + 2);
    const std::string line = head.substr(pos + 2, next == std::string::npos ? std::string::npos : next - pos - 2);
    const size_t colon = line.find(':');
    if (colon != std::string::npos) {
      std::string k = line.substr(0, colon);
      for (auto& c : k) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
      h.headers[k] = line.substr(line.find_first_not_of(' ', colon + 1));
    }
    pos = next;
  }
  h.body = in.substr(end + 4);
  return h;
}

inline Http Request(int port, const std::string& method, const std::string& target, const std::string& body = "",
                    const std::map<std::string, std::string>& headers = {}) {
  std::string req = method + " " + target + " HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n";
  for (const auto& [k, v] : headers) req += k + ": " + v + "\r\n";
  if (!body.empty() || method == "POST")
    req += "Content-Type: application/json\r\nContent-Length: " + std::to_string(body.size()) + "\r\n";
  req += "\r\n" + body;
  return RawHttp(port, req);
}

// A program (absolute path first) in a child process, its stdout and stderr collected. A
// sanitizer report in its output (ThreadSanitizer in .ci/tsan.sh, ASan/UBSan in
// .ci/sanitize.sh) fails the test that started it, whatever the test itself checked.
class ChildProcess {
 public:
  explicit ChildProcess(std::vector<std::string> args, std::string what = "a child process")
      : what_(std::move(what)) {
    int fds[2];
    if (pipe(fds) != 0) throw std::runtime_error("pipe");
    pid_ = fork();
    if (pid_ == 0) {
      dup2(fds[1], STDERR_FILENO);
      dup2(fds[1], STDOUT_FILENO);
      close(fds[0]);
      close(fds[1]);
      std::vector<char*> argv;
      for (auto& a : args) argv.push_back(a.data());
      argv.push_back(nullptr);
      execv(argv[0], argv.data());
      _exit(127);
    }
    close(fds[1]);
    fd_ = fds[0];
    reader_ = std::thread([this]() {
      char buf[4096];
      for (;;) {
        const ssize_t n = read(fd_, buf, sizeof buf);
        if (n <= 0) break;
        std::lock_guard<std::mutex> lock(m_);
        log_.append(buf, static_cast<size_t>(n));
      }
    });
  }
  ~ChildProcess() {
    if (pid_ > 0) Kill();
    if (reader_.joinable()) reader_.join();
    if (fd_ >= 0) close(fd_);
    for (const char* marker : {"WARNING: ThreadSanitizer", "ERROR: AddressSanitizer", "ERROR: LeakSanitizer",
                               "runtime error:"}) {
      if (log_.find(marker) != std::string::npos) {
        ADD_FAILURE() << what_ << " reported \"" << marker << "\":\n" << log_;
        break;
      }
    }
  }
  ChildProcess(const ChildProcess&) = delete;
  ChildProcess& operator=(const ChildProcess&) = delete;
  pid_t pid() const { return pid_; }
  std::string Log() {
    std::lock_guard<std::mutex> lock(m_);
    return log_;
  }
  // Whether the process has exited (reaped; pid() is then -1).
  bool Exited() {
    int status = 0;
    if (pid_ > 0 && waitpid(pid_, &status, WNOHANG) == pid_) pid_ = -1;
    return pid_ <= 0;
  }
  // kill -9; returns when the process is gone.
  void Kill() { Signal(SIGKILL); }
  // SIGTERM; returns the exit code.
  int Terminate() { return Signal(SIGTERM); }
  // Sends sig, waits for the process; returns its exit code (128 + signal when killed).
  int Signal(int sig) {
    if (pid_ <= 0) return -1;
    kill(pid_, sig);
    int status = 0;
    waitpid(pid_, &status, 0);
    pid_ = -1;
    if (reader_.joinable()) reader_.join();
    return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  }

 private:
  std::string what_;
  pid_t pid_ = -1;
  int fd_ = -1;
  std::thread reader_;
  std::mutex m_;
  std::string log_;
};

inline std::vector<std::string> ServeArgs(const std::string& data_dir, const std::vector<std::string>& extra,
                                          const std::vector<std::string>& wrapper) {
  std::vector<std::string> args = wrapper;
  for (const std::string& a : {std::string(GAINTUNE_CLI), std::string("serve"), std::string("--listen"),
                              std::string("127.0.0.1:0"), std::string("--data"), data_dir, std::string("--quiet")})
    args.push_back(a);
  args.insert(args.end(), extra.begin(), extra.end());
  return args;
}

// `gaintune serve` in a child process; its output is scanned for the bound port.
class ServerProcess {
 public:
  // wrapper: a command (absolute path first) that runs the server's command line, e.g. unshare
  // for a server on a small file system of its own.
  ServerProcess(const std::string& data_dir, const std::vector<std::string>& extra = {},
                const std::vector<std::string>& wrapper = {})
      : child_(ServeArgs(data_dir, extra, wrapper), "the server process") {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
    const std::string key = "listening on http://127.0.0.1:";
    while (std::chrono::steady_clock::now() < deadline) {
      const std::string log = child_.Log();
      const size_t at = log.find(key);
      if (at != std::string::npos) {
        port_ = std::atoi(log.c_str() + at + key.size());
        return;
      }
      if (child_.Exited()) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    throw std::runtime_error("gaintune serve did not start: " + Log());
  }
  int port() const { return port_; }
  std::string url() const { return "http://127.0.0.1:" + std::to_string(port_); }
  std::string Log() { return child_.Log(); }
  void Kill() { child_.Kill(); }
  int Terminate() { return child_.Terminate(); }

 private:
  ChildProcess child_;
  int port_ = 0;
};

// A fresh folder under the system's temporary folder, removed with the object.
struct TempDir {
  std::string path;
  TempDir() {
    std::string t = (std::filesystem::temp_directory_path() / "gaintune-svc-XXXXXX").string();
    if (!mkdtemp(t.data())) throw std::runtime_error("mkdtemp");
    path = t;
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path, ec);
  }
};

// Polls GET /api/v1/jobs/{id} until the job is finished (or timeout_s); returns the last job.
inline nlohmann::json WaitFinished(int port, const std::string& id, double timeout_s = 30,
                                   const std::map<std::string, std::string>& headers = {}) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  nlohmann::json j;
  while (std::chrono::steady_clock::now() < deadline) {
    const Http h = Request(port, "GET", "/api/v1/jobs/" + id, "", headers);
    if (h.status != 200) throw std::runtime_error("GET job: " + std::to_string(h.status) + " " + h.body);
    j = h.Json();
    const std::string s = j["status"];
    if (s == "succeeded" || s == "failed" || s == "cancelled") return j;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return j;
}

}  // namespace gaintune::testing
