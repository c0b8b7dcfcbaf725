#pragma once
// A route table over cpp-httplib: routes are OpenAPI path templates ("/v1/jobs/{id}"), so the
// same strings are served and documented (tests/service check docs/openapi.json against them). A
// last parameter written "{name...}" takes the rest of the path, '/' included (documented "{name}").
// It answers 404 for an unknown path, 405 with an Allow header for a known path with another
// method, 401 for a write route without the bearer token, and turns HttpError / ConfigError /
// anything else into the JSON error body.
#include <httplib.h>

#include <functional>
#include <map>
#include <regex>
#include <string>
#include <vector>

#include "engine/config/config_reader.hpp"

namespace regocal::http {

struct Request {
  const httplib::Request& http;
  std::map<std::string, std::string> path;  // template parameters, e.g. {"id": "12"}
};
using Handler = std::function<void(const Request&, httplib::Response&)>;

struct RouteInfo {
  std::string method;  // "GET", "POST", "DELETE"
  std::string path;    // OpenAPI template
  bool write = false;  // needs the bearer token
};

class Router {
 public:
  // `token` empty: write routes are open (the server then only binds loopback addresses).
  explicit Router(std::string token) : token_(std::move(token)) {}
  // Host header values ("127.0.0.1:8080", case-insensitive) the server answers; empty = any. A
  // loopback server sets them, so that a page on another site reaching it through DNS rebinding
  // (Host: attacker.example) is refused before any route runs.
  void set_allowed_hosts(std::vector<std::string> hosts) { hosts_ = std::move(hosts); }
  void add(const std::string& method, const std::string& path, bool write, Handler handler);
  void dispatch(const httplib::Request& req, httplib::Response& res) const;
  std::vector<RouteInfo> routes() const;

 private:
  struct Route {
    RouteInfo info;
    std::regex pattern;
    std::vector<std::string> names;
    Handler handler;
  };
  bool authorised(const httplib::Request& req) const;
  bool host_allowed(const httplib::Request& req) const;
  std::vector<Route> routes_;
  std::string token_;
  std::vector<std::string> hosts_;
};

// Writes {"error": {"status", "field", "message"}} with that status.
void send_error(httplib::Response& res, int status, const std::string& field, const std::string& message);
void send_json(httplib::Response& res, int status, const json& body);

// The request body as JSON: 415 unless Content-Type is application/json, 400 naming the byte
// offset when it does not parse or a number does not fit a double (1e400).
json json_body(const httplib::Request& req);

// Query parameters checked against the names a route accepts (400 naming an unknown one). Parsed
// from the request target, splitting each pair at its FIRST '=', so a value may hold '='
// (param=dotted.key=min:max); httplib's own parser keeps only the text after the last one.
class Query {
 public:
  Query(const httplib::Request& req, std::vector<std::string> allowed);
  std::optional<std::string> text(const std::string& name) const;
  std::vector<std::string> texts(const std::string& name) const;  // repeatable
  std::optional<long> integer(const std::string& name, long lo, long hi) const;
  bool boolean(const std::string& name, bool fallback) const;

 private:
  std::multimap<std::string, std::string> params_;
};

}  // namespace regocal::http
