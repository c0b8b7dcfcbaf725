#pragma once
// cpp-httplib's server with the connection handling a public port needs (httplib 0.11 has
// neither): a deadline for each request's headers and body together, so a client that trickles
// a header line every few seconds is dropped instead of holding an HTTP thread for ever (the
// per-read timeout restarts with every byte); a limit of concurrent connections per client
// address; and the raw bytes of each request's header block, since httplib percent-decodes header
// values and a token must be compared exactly as it was sent.
//
// It replaces httplib's per-connection loop (Server::process_and_close_socket) with the same loop
// over its own socket stream; parsing, routing and responses stay httplib's.
#include <httplib.h>

#include <chrono>
#include <map>
#include <mutex>
#include <optional>
#include <string>

namespace regocal::http {

struct ConnectionLimits {
  double request_deadline_s = 10.0;  // from the first byte of a request to the end of its body
  int per_address = 16;              // concurrent connections from one client address
};

class GuardedServer : public httplib::Server {
 public:
  explicit GuardedServer(ConnectionLimits limits) : limits_(limits) {}

  // The raw value of header `name` (case-insensitive) of the request being handled on this
  // thread, exactly as received (no percent-decoding); empty optional when absent or when not
  // called from a handler.
  static std::optional<std::string> raw_header(const std::string& name);

 private:
  bool process_and_close_socket(socket_t sock) override;
  bool admit(const std::string& address);
  void leave(const std::string& address);

  ConnectionLimits limits_;
  std::mutex mutex_;
  std::map<std::string, int> open_;  // client address -> connections
};

}  // namespace regocal::http
