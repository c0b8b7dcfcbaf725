#include "service/http/connection_guard.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cstring>

namespace regocal::http {

namespace {

using Clock = std::chrono::steady_clock;

// The header block of the request the current thread is reading or handling.
thread_local const std::string* current_raw_headers = nullptr;

std::string address_of(socket_t sock, int* port) {
  sockaddr_storage a{};
  socklen_t len = sizeof a;
  *port = 0;
  if (getpeername(sock, reinterpret_cast<sockaddr*>(&a), &len) != 0) return "";
  char buf[INET6_ADDRSTRLEN] = "";
  if (a.ss_family == AF_INET) {
    auto* in = reinterpret_cast<sockaddr_in*>(&a);
    inet_ntop(AF_INET, &in->sin_addr, buf, sizeof buf);
    *port = ntohs(in->sin_port);
  } else if (a.ss_family == AF_INET6) {
    auto* in6 = reinterpret_cast<sockaddr_in6*>(&a);
    inet_ntop(AF_INET6, &in6->sin6_addr, buf, sizeof buf);
    *port = ntohs(in6->sin6_port);
  }
  return buf;
}

// Waits until `sock` is ready for `events` or `ms` pass (ms < 0: no wait); > 0 ready, 0 timeout.
int wait_for(socket_t sock, short events, int ms) {
  pollfd p{sock, events, 0};
  while (true) {
    int r = ::poll(&p, 1, ms);
    if (r < 0 && errno == EINTR) continue;
    return r;
  }
}

// A socket stream whose reads share one deadline per request (set by the connection loop), and
// which keeps the bytes of the header block it read.
class DeadlineStream final : public httplib::Stream {
 public:
  DeadlineStream(socket_t sock, const std::atomic<socket_t>& server_socket, double read_timeout_s, double write_timeout_s)
      : sock_(sock), server_socket_(server_socket), read_timeout_ms_(static_cast<int>(read_timeout_s * 1000)), write_timeout_ms_(static_cast<int>(write_timeout_s * 1000)) {}

  void start_request(Clock::time_point deadline) {
    deadline_ = deadline;
    raw_headers_.clear();
    headers_done_ = false;
  }
  const std::string& raw_headers() const { return raw_headers_; }
  bool timed_out() const { return timed_out_; }

  bool is_readable() const override { return buffered() || wait_for(sock_, POLLIN, read_timeout_ms_) > 0; }
  bool buffered() const { return pos_ < buf_.size(); }  // bytes of a pipelined next request
  bool is_writable() const override { return wait_for(sock_, POLLOUT, write_timeout_ms_) > 0; }

  // httplib reads the header block one byte at a time: serve those reads from a buffer filled by
  // one recv, as httplib's own SocketStream does, instead of a poll and a recv per byte.
  ssize_t read(char* ptr, size_t size) override {
    if (pos_ == buf_.size()) {
      ssize_t n = fill();
      if (n <= 0) return n;
    }
    const size_t n = std::min(size, buf_.size() - pos_);
    std::memcpy(ptr, buf_.data() + pos_, n);
    pos_ += n;
    if (!headers_done_) keep_header_bytes(ptr, n);
    return static_cast<ssize_t>(n);
  }

  ssize_t write(const char* ptr, size_t size) override {
    // Timed out: no answer (httplib would send 400 and keep reading the trickle as new requests).
    if (timed_out_ || wait_for(sock_, POLLOUT, write_timeout_ms_) <= 0) return -1;
    ssize_t n;
    do {
      n = ::send(sock_, ptr, size, MSG_NOSIGNAL);
    } while (n < 0 && errno == EINTR);
    return n;
  }

  void get_remote_ip_and_port(std::string& ip, int& port) const override { ip = address_of(sock_, &port); }
  void get_local_ip_and_port(std::string& ip, int& port) const override {
    sockaddr_storage a{};
    socklen_t len = sizeof a;
    port = 0;
    ip.clear();
    if (getsockname(sock_, reinterpret_cast<sockaddr*>(&a), &len) != 0) return;
    char buf[INET6_ADDRSTRLEN] = "";
    if (a.ss_family == AF_INET) {
      inet_ntop(AF_INET, &reinterpret_cast<sockaddr_in*>(&a)->sin_addr, buf, sizeof buf);
      port = ntohs(reinterpret_cast<sockaddr_in*>(&a)->sin_port);
    } else if (a.ss_family == AF_INET6) {
      inet_ntop(AF_INET6, &reinterpret_cast<sockaddr_in6*>(&a)->sin6_addr, buf, sizeof buf);
      port = ntohs(reinterpret_cast<sockaddr_in6*>(&a)->sin6_port);
    }
    ip = buf;
  }
  socket_t socket() const override { return sock_; }

 private:
  // One recv into the buffer, waiting in slices of 100 ms: a stopping server (its listening socket
  // closed) must not wait for a slow client's deadline before it can exit.
  ssize_t fill() {
    const auto quiet_until = Clock::now() + std::chrono::milliseconds(read_timeout_ms_);
    while (true) {
      if (server_socket_.load() == INVALID_SOCKET) return -1;
      const auto until = std::min(deadline_, quiet_until);
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(until - Clock::now()).count();
      if (left <= 0) {  // past the request's deadline, or silent for the read timeout: the connection closes
        timed_out_ = true;
        return -1;
      }
      const int r = wait_for(sock_, POLLIN, static_cast<int>(std::min<long long>(left, 100)));
      if (r < 0) return -1;
      if (r > 0) break;
    }
    buf_.resize(4096);
    ssize_t n;
    do {
      n = ::recv(sock_, buf_.data(), buf_.size(), 0);
    } while (n < 0 && errno == EINTR);
    buf_.resize(n > 0 ? static_cast<size_t>(n) : 0);
    pos_ = 0;
    return n;
  }

  // Bytes up to the blank line that ends the headers (httplib reads them in small chunks; the
  // body's bytes after it are not kept). Capped: httplib refuses longer header blocks anyway.
  void keep_header_bytes(const char* p, size_t n) {
    raw_headers_.append(p, std::min(n, size_t{65536}));
    const auto end = raw_headers_.find("\r\n\r\n");
    if (end != std::string::npos) {
      raw_headers_.resize(end + 2);
      headers_done_ = true;
    } else if (raw_headers_.size() > 65536) {
      headers_done_ = true;
    }
  }

  socket_t sock_;
  const std::atomic<socket_t>& server_socket_;
  int read_timeout_ms_, write_timeout_ms_;
  Clock::time_point deadline_ = Clock::now();
  std::string raw_headers_;
  bool headers_done_ = false;
  bool timed_out_ = false;
  std::string buf_;  // received, not yet read by httplib
  size_t pos_ = 0;
};

// A minimal answer for a connection refused before httplib sees it.
void refuse(socket_t sock, const std::string& message) {
  const std::string body = "{\"error\": {\"status\": 503, \"field\": null, \"message\": \"" + message + "\"}}";
  const std::string r = "HTTP/1.1 503 Service Unavailable\r\nContent-Type: application/json\r\nConnection: close\r\nRetry-After: 5\r\nContent-Length: " +
                        std::to_string(body.size()) + "\r\n\r\n" + body;
  if (wait_for(sock, POLLOUT, 1000) > 0) (void)::send(sock, r.data(), r.size(), MSG_NOSIGNAL);
}

}  // namespace

std::optional<std::string> GuardedServer::raw_header(const std::string& name) {
  if (!current_raw_headers) return std::nullopt;
  const std::string& h = *current_raw_headers;
  size_t pos = h.find("\r\n");  // skip the request line
  while (pos != std::string::npos && pos + 2 < h.size()) {
    const size_t start = pos + 2;
    const size_t end = h.find("\r\n", start);
    const std::string line = h.substr(start, end == std::string::npos ? std::string::npos : end - start);
    const size_t colon = line.find(':');
    if (colon == name.size() && strncasecmp(line.data(), name.data(), name.size()) == 0) {
      size_t b = colon + 1, e = line.size();
      while (b < e && (line[b] == ' ' || line[b] == '\t')) ++b;
      while (e > b && (line[e - 1] == ' ' || line[e - 1] == '\t')) --e;
      return line.substr(b, e - b);
    }
    pos = end;
  }
  return std::nullopt;
}

bool GuardedServer::admit(const std::string& address) {
  std::lock_guard<std::mutex> lock(mutex_);
  int& n = open_[address];
  if (n >= limits_.per_address) return false;
  ++n;
  return true;
}

void GuardedServer::leave(const std::string& address) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (--open_[address] <= 0) open_.erase(address);
}

// httplib's keep-alive loop (process_server_socket_core), over DeadlineStream.
bool GuardedServer::process_and_close_socket(socket_t sock) {
  int port = 0;
  const std::string address = address_of(sock, &port);
  bool ret = false;
  if (!admit(address)) {
    refuse(sock, "too many connections from this address; close some and retry");
  } else {
    DeadlineStream strm(sock, svr_sock_, static_cast<double>(read_timeout_sec_) + read_timeout_usec_ / 1e6,
                        static_cast<double>(write_timeout_sec_) + write_timeout_usec_ / 1e6);
    auto count = keep_alive_max_count_;
    auto idle_until = Clock::now() + std::chrono::seconds(keep_alive_timeout_sec_);
    while (svr_sock_ != INVALID_SOCKET && count > 0) {
      // Keep-alive: wait for the next request in short slices, so a stopping server is noticed.
      if (!strm.buffered()) {
        const auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(idle_until - Clock::now()).count();
        if (ms <= 0) break;
        const int r = wait_for(sock, POLLIN, static_cast<int>(std::min<long long>(ms, 100)));
        if (r < 0) break;
        if (r == 0) continue;
      }
      strm.start_request(Clock::now() + std::chrono::milliseconds(static_cast<long long>(limits_.request_deadline_s * 1000)));
      current_raw_headers = &strm.raw_headers();
      bool connection_closed = false;
      ret = process_request(strm, count == 1, connection_closed, nullptr);
      current_raw_headers = nullptr;
      if (!ret || connection_closed || strm.timed_out()) break;
      --count;
      idle_until = Clock::now() + std::chrono::seconds(keep_alive_timeout_sec_);
    }
    leave(address);
  }
  ::shutdown(sock, SHUT_RDWR);
  ::close(sock);
  return ret;
}

}  // namespace regocal::http
