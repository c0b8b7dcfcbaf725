// Slow clients and header hygiene: a request's headers and body have one deadline, connections
// per client address are limited, the Host header is checked on loopback, the token is compared
// as sent, numbers that do not fit a double are reported in our words.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include "service_test_support.hpp"

using namespace regocal;
using namespace regocal::test;

namespace {

using Clock = std::chrono::steady_clock;

// A raw TCP connection to the server (httplib's client would send a whole request at once).
struct RawConnection {
  int fd = -1;
  explicit RawConnection(int port) {
    fd = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<uint16_t>(port));
    inet_pton(AF_INET, "127.0.0.1", &a.sin_addr);
    REQUIRE(::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0);
  }
  ~RawConnection() { ::close(fd); }
  bool send_text(const std::string& s) { return ::send(fd, s.data(), s.size(), MSG_NOSIGNAL) == static_cast<ssize_t>(s.size()); }
  // True when the server closed the connection (recv 0 or an error) within `ms`.
  bool closed_within(int ms, std::string* got = nullptr) {
    pollfd p{fd, POLLIN, 0};
    auto end = Clock::now() + std::chrono::milliseconds(ms);
    while (Clock::now() < end) {
      int left = static_cast<int>(std::chrono::duration_cast<std::chrono::milliseconds>(end - Clock::now()).count());
      if (::poll(&p, 1, std::max(1, left)) <= 0) continue;
      char buf[4096];
      ssize_t n = ::recv(fd, buf, sizeof buf, 0);
      if (n <= 0) return true;
      if (got) got->append(buf, static_cast<size_t>(n));
    }
    return false;
  }
};

// A client that sends a header line every 0.5 s and never ends its headers.
void trickle_headers(RawConnection& c, std::atomic<bool>& stop) {
  c.send_text("GET /v1/health HTTP/1.1\r\nHost: 127.0.0.1\r\n");
  while (!stop.load()) {
    if (!c.send_text("X-Slow: 1\r\n")) return;
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
  }
}

std::unique_ptr<http::Server> start(const std::string& db, int http_threads, double deadline_s, int per_address = 16) {
  http::ServerOptions o;
  o.db_path = db;
  o.workers = 1;
  o.http_threads = http_threads;
  o.token = "test-token";
  o.request_deadline_s = deadline_s;
  o.max_connections_per_address = per_address;
  o.host_names = {"regocal.test"};
  auto s = std::make_unique<http::Server>(o);
  s->start();
  return s;
}

}  // namespace

TEST_CASE("a slow-header client is dropped at the request deadline while health answers", "[service][hygiene]") {
  for (int threads : {4, 1}) {
    INFO("http threads " << threads);
    ScratchDir dir;
    auto server = start(dir.file("store.db"), threads, 2.0);
    RawConnection slow(server->port());
    std::atomic<bool> stop{false};
    std::thread trickler([&] { trickle_headers(slow, stop); });
    std::this_thread::sleep_for(std::chrono::milliseconds(200));  // the slow client holds a thread first
    // Health answers: at once with spare threads, with one thread once the slow client is dropped.
    const auto t0 = Clock::now();
    httplib::Client c("127.0.0.1", server->port());
    c.set_read_timeout(10, 0);
    auto r = c.Get("/v1/health");
    REQUIRE(r);
    CHECK(r->status == 200);
    const double health_s = std::chrono::duration<double>(Clock::now() - t0).count();
    CHECK(health_s < (threads == 1 ? 3.5 : 1.0));
    // The slow client is disconnected within the 2 s deadline (plus the poll slice), though it
    // never stopped sending.
    CHECK(slow.closed_within(3000));
    const double closed_s = std::chrono::duration<double>(Clock::now() - t0).count();
    CHECK(closed_s < 3.5);
    stop = true;
    trickler.join();
    server->stop();
  }
}

TEST_CASE("connections per client address are limited", "[service][hygiene]") {
  ScratchDir dir;
  auto server = start(dir.file("store.db"), 6, 5.0, 2);
  RawConnection a(server->port()), b(server->port());
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  RawConnection third(server->port());
  std::string got;
  CHECK(third.closed_within(2000, &got));
  CHECK(got.rfind("HTTP/1.1 503", 0) == 0);
  CHECK(got.find("too many connections") != std::string::npos);
  ::close(a.fd);
  a.fd = -1;
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  httplib::Client c("127.0.0.1", server->port());
  auto r = c.Get("/v1/health");
  REQUIRE(r);
  CHECK(r->status == 200);
}

TEST_CASE("Host must be the bound address on loopback, the token is compared as sent, overflow is ours", "[service][hygiene]") {
  ScratchDir dir;
  TestServer s(dir.file("store.db"));
  const std::string port = std::to_string(s.server->port());
  CHECK(s.get("/v1/health")->status == 200);  // httplib sends Host: 127.0.0.1:PORT
  CHECK(s.get("/v1/health", {{"Host", "localhost:" + port}})->status == 200);
  require_error(s.get("/v1/health", {{"Host", "attacker.example:" + port}}), 421, "Host");
  require_error(s.get("/v1/health", {{"Host", "127.0.0.1:1"}}), 421, "Host");

  // "%2D" is '-': httplib would decode it to the right token.
  httplib::Headers encoded = {{"Authorization", "Bearer test%2Dtoken"}};
  require_error(s.client->Post("/v1/jobs", encoded, tiny_job(3).dump(), "application/json"), 401, "Authorization");
  httplib::Headers right = {{"Authorization", "Bearer test-token"}};
  auto ok = s.client->Post("/v1/jobs", right, std::string("{}"), "application/json");
  REQUIRE(ok);
  CHECK(ok->status == 400);  // past the token check

  std::string body = tiny_job(3).dump();
  body.replace(body.find("\"budget\":3"), 10, "\"budget\":1e400");
  auto r = s.client->Post("/v1/jobs", s.auth(), body, "application/json");
  require_error(r, 400, "");
  const std::string msg = json::parse(r->body)["error"]["message"];
  CHECK(msg.find("1e400 at byte " + std::to_string(body.find("1e400"))) != std::string::npos);
  CHECK(msg.find("json.exception") == std::string::npos);
}

TEST_CASE("loopback addresses are parsed, not matched by prefix, and a blank token is refused", "[service][hygiene]") {
  for (const std::string a : {"127.0.0.1", "127.1.2.3", "::1", "[::1]", "localhost", "::ffff:127.0.0.1"}) {
    INFO(a);
    CHECK(http::is_loopback_address(a));
  }
  for (const std::string a : {"127.evil.example", "127.0.0.1.evil.example", "0.0.0.0", "10.0.0.1", "::", "128.0.0.1", "1270.0.0.1", ""}) {
    INFO(a);
    CHECK_FALSE(http::is_loopback_address(a));
  }
  ScratchDir dir;
  http::ServerOptions o;
  o.db_path = dir.file("store.db");
  o.token = " \t\n";
  CHECK_THROWS_AS(http::Server(o), ConfigError);
  o.token = "";
  o.bind_address = "127.evil.example";
  CHECK_THROWS_AS(http::Server(o), ConfigError);  // not loopback, no token
}
