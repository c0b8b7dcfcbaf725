#include "service/http/router.hpp"

#include <openssl/crypto.h>

#include <algorithm>
#include <iostream>
#include <strings.h>

#include "db/database.hpp"
#include "engine/experiments/experiment.hpp"
#include "service/http/connection_guard.hpp"
#include "service/http/errors.hpp"

namespace regocal::http {

namespace {

// "field 'a.b': message" (ConfigError::what) -> "message"; the field goes in its own member.
std::string strip_field_prefix(const ConfigError& e) {
  std::string msg = e.what();
  const std::string prefix = "field '" + e.field() + "': ";
  if (!e.field().empty() && msg.rfind(prefix, 0) == 0) return msg.substr(prefix.size());
  return msg;
}

// "number 1e400 at byte 12 does not fit a double (|x| <= 1.8e308)": the literal is in the
// library's message ("number overflow parsing '1e400'"); found again in the body for its offset.
std::string number_overflow_message(const std::string& body, const std::string& what) {
  const auto a = what.find('\'');
  const auto b = a == std::string::npos ? a : what.find('\'', a + 1);
  if (b == std::string::npos) return "a number in the body does not fit a double (|x| <= 1.8e308)";
  const std::string literal = what.substr(a + 1, b - a - 1);
  const auto at = body.find(literal);
  return "number " + literal.substr(0, 40) + (at == std::string::npos ? std::string() : " at byte " + std::to_string(at)) +
         " does not fit a double (|x| <= 1.8e308)";
}

}  // namespace

void send_json(httplib::Response& res, int status, const json& body) {
  res.status = status;
  res.set_content(body.dump(), "application/json");
}

void send_error(httplib::Response& res, int status, const std::string& field, const std::string& message) {
  send_json(res, status, {{"error", {{"status", status}, {"field", field.empty() ? json(nullptr) : json(field)}, {"message", message}}}});
}

void Router::add(const std::string& method, const std::string& path, bool write, Handler handler) {
  // "{name}" matches one path segment, "{name...}" (last) the rest of the path, '/' included, and
  // is listed as "{name}" (its OpenAPI form); everything else is literal.
  std::string re, documented;
  std::vector<std::string> names;
  for (size_t i = 0; i < path.size(); ++i) {
    if (path[i] == '{') {
      size_t end = path.find('}', i);
      std::string name = path.substr(i + 1, end - i - 1);
      const bool rest = name.size() > 3 && name.compare(name.size() - 3, 3, "...") == 0;
      if (rest) name.resize(name.size() - 3);
      if (rest && end + 1 != path.size()) throw std::logic_error("route " + path + ": {" + name + "...} must come last");
      names.push_back(name);
      re += rest ? "(.+)" : "([^/]+)";
      documented += "{" + name + "}";
      i = end;
      continue;
    } else if (std::string("\\^$.|?*+()[]").find(path[i]) != std::string::npos) {
      re += std::string("\\") + path[i];
    } else {
      re += path[i];
    }
    documented += path[i];
  }
  routes_.push_back({{method, documented, write}, std::regex(re), names, std::move(handler)});
}

std::vector<RouteInfo> Router::routes() const {
  std::vector<RouteInfo> out;
  for (const auto& r : routes_) out.push_back(r.info);
  return out;
}

bool Router::authorised(const httplib::Request& req) const {
  if (token_.empty()) return true;
  // The header as it was sent: httplib percent-decodes header values, which would let
  // "Bearer %74oken" pass for "Bearer token". Outside GuardedServer (no raw bytes), refuse any '%'.
  std::string h;
  if (auto raw = GuardedServer::raw_header("Authorization")) {
    h = *raw;
  } else {
    h = req.get_header_value("Authorization");
    if (h.find('%') != std::string::npos) return false;
  }
  const std::string scheme = "Bearer ";
  if (h.size() != scheme.size() + token_.size() || h.compare(0, scheme.size(), scheme) != 0) return false;
  // Constant time: the comparison must not reveal how many leading characters were right.
  return CRYPTO_memcmp(h.data() + scheme.size(), token_.data(), token_.size()) == 0;
}

bool Router::host_allowed(const httplib::Request& req) const {
  if (hosts_.empty()) return true;
  const std::string host = req.get_header_value("Host");
  return std::any_of(hosts_.begin(), hosts_.end(), [&](const std::string& h) {
    return h.size() == host.size() && strncasecmp(h.data(), host.data(), h.size()) == 0;
  });
}

void Router::dispatch(const httplib::Request& req, httplib::Response& res) const {
  if (!host_allowed(req)) {
    send_error(res, 421, "Host", "this server answers only requests for its own address (Host " +
                                     (hosts_.empty() ? std::string() : hosts_.front()) + " or a name given with serve --host-name)");
    return;
  }
  const Route* match = nullptr;
  std::smatch m;
  std::string allow;
  const std::string method = req.method == "HEAD" ? "GET" : req.method;
  for (const auto& r : routes_) {
    std::smatch mm;
    if (!std::regex_match(req.path, mm, r.pattern)) continue;
    if (allow.find(r.info.method) == std::string::npos) allow += (allow.empty() ? "" : ", ") + r.info.method;
    if (r.info.method == method && !match) {
      match = &r;
      m = mm;
    }
  }
  if (!match) {
    if (allow.empty()) {
      send_error(res, 404, "", "no such resource; see /v1/health, /v1/version and docs/openapi.json for the API");
    } else {
      res.set_header("Allow", allow);
      send_error(res, 405, "", "method " + req.method + " is not allowed here; allowed: " + allow);
    }
    return;
  }
  if (match->info.write && !authorised(req)) {
    res.set_header("WWW-Authenticate", "Bearer");
    send_error(res, 401, "Authorization", "this endpoint needs the header 'Authorization: Bearer <token>' with the server's token");
    return;
  }
  Request r{req, {}};
  for (size_t i = 0; i < match->names.size(); ++i) r.path[match->names[i]] = m[static_cast<int>(i) + 1].str();
  try {
    match->handler(r, res);
  } catch (const HttpError& e) {
    send_error(res, e.status(), e.field(), e.what());
  } catch (const ConfigError& e) {
    send_error(res, 400, e.field(), strip_field_prefix(e));
  } catch (const json::exception& e) {
    // A value of the wrong JSON type reached a handler unchecked: still the client's input.
    send_error(res, 400, "", std::string("invalid JSON value: ") + e.what());
  } catch (const DbError& e) {
    std::cerr << "regocal serve: " << req.method << " " << req.path << ": " << e.what() << "\n";
    send_error(res, 503, "", "the database is busy or unavailable; retry later");
  } catch (const std::exception& e) {
    // The log gets the details; the client gets no paths, SQL or traces.
    std::cerr << "regocal serve: " << req.method << " " << req.path << ": " << e.what() << "\n";
    send_error(res, 500, "", "internal error");
  }
}

json json_body(const httplib::Request& req) {
  std::string type = req.get_header_value("Content-Type");
  type = type.substr(0, type.find(';'));
  while (!type.empty() && type.back() == ' ') type.pop_back();
  for (auto& c : type) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (type != "application/json") {
    throw HttpError(415, "Content-Type", "the body must be JSON with 'Content-Type: application/json'");
  }
  try {
    return json::parse(req.body);
  } catch (const json::parse_error& e) {
    throw HttpError(400, "", "malformed JSON at byte " + std::to_string(e.byte));
  } catch (const json::out_of_range& e) {
    // A number too large for a double (1e400): say where, in our words, not the library's.
    throw HttpError(400, "", number_overflow_message(req.body, e.what()));
  }
}

Query::Query(const httplib::Request& req, std::vector<std::string> allowed) {
  const auto q = req.target.find('?');
  if (q != std::string::npos) {
    const std::string query = req.target.substr(q + 1);
    size_t start = 0;
    while (start <= query.size()) {
      size_t end = query.find('&', start);
      if (end == std::string::npos) end = query.size();
      const std::string pair = query.substr(start, end - start);
      if (!pair.empty()) {
        const size_t eq = pair.find('=');
        std::string key = httplib::detail::decode_url(pair.substr(0, eq), true);
        std::string value = eq == std::string::npos ? "" : httplib::detail::decode_url(pair.substr(eq + 1), true);
        params_.emplace(std::move(key), std::move(value));
      }
      start = end + 1;
    }
  }
  for (const auto& [name, value] : params_) {
    if (std::find(allowed.begin(), allowed.end(), name) == allowed.end()) {
      std::string list;
      for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
      throw HttpError(400, name, "unknown query parameter; this endpoint accepts: " + (list.empty() ? std::string("none") : list));
    }
  }
}

std::optional<std::string> Query::text(const std::string& name) const {
  auto n = params_.count(name);
  if (n == 0) return std::nullopt;
  if (n > 1) throw HttpError(400, name, "may be given only once");
  return params_.find(name)->second;
}

std::vector<std::string> Query::texts(const std::string& name) const {
  std::vector<std::string> out;
  auto [b, e] = params_.equal_range(name);
  for (auto it = b; it != e; ++it) out.push_back(it->second);
  return out;
}

std::optional<long> Query::integer(const std::string& name, long lo, long hi) const {
  auto t = text(name);
  if (!t) return std::nullopt;
  char* end = nullptr;
  errno = 0;
  long v = std::strtol(t->c_str(), &end, 10);
  if (t->empty() || errno != 0 || end != t->c_str() + t->size() || v < lo || v > hi) {
    throw HttpError(400, name, "must be an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], got '" + *t + "'");
  }
  return v;
}

bool Query::boolean(const std::string& name, bool fallback) const {
  auto t = text(name);
  if (!t) return fallback;
  if (*t == "true" || *t == "1") return true;
  if (*t == "false" || *t == "0") return false;
  throw HttpError(400, name, "must be true or false, got '" + *t + "'");
}

}  // namespace regocal::http
