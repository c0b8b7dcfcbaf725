#include "service/common/api_client.hpp"

#include <httplib.h>

#include <cctype>
#include <cstdlib>
#include <fstream>
#include <sstream>

namespace regocal {

ApiError::ApiError(int status, std::string field, const std::string& message)
    : std::runtime_error(message), status_(status), field_(std::move(field)) {}

ApiClient::ApiClient(const std::string& server, std::string token) : server_(server), token_(std::move(token)) {
  if (server_.rfind("http://", 0) != 0) throw ConfigError("--server", "must be an http:// URL, e.g. http://127.0.0.1:8080, got '" + server + "'");
  while (!server_.empty() && server_.back() == '/') server_.pop_back();
  http_ = std::make_unique<httplib::Client>(server_);
  http_->set_connection_timeout(10, 0);
  http_->set_read_timeout(60, 0);
  if (!token_.empty()) http_->set_bearer_token_auth(token_);
}

ApiClient::~ApiClient() = default;

namespace {

// The server's JSON error body ({"error": {"status", "field", "message"}}) or a plain message.
[[noreturn]] void throw_answer(const std::string& what, const httplib::Result& r) {
  if (!r) throw std::runtime_error(what + ": no answer from the server (" + httplib::to_string(r.error()) + ")");
  std::string field, message = r->body;
  try {
    json e = json::parse(r->body).at("error");
    if (e.contains("field") && e["field"].is_string()) field = e["field"].get<std::string>();
    message = e.at("message").get<std::string>();
  } catch (const std::exception&) {
    // not our error body: keep the text
  }
  throw ApiError(r->status, field,
                 what + ": the server answered " + std::to_string(r->status) + (field.empty() ? "" : ", field '" + field + "'") + ": " + message);
}

json parse_answer(const std::string& what, const httplib::Result& r) {
  if (!r || r->status < 200 || r->status >= 300) throw_answer(what, r);
  try {
    return json::parse(r->body);
  } catch (const json::parse_error&) {
    throw std::runtime_error(what + ": the server's answer is not JSON");
  }
}

}  // namespace

json ApiClient::get(const std::string& path) { return parse_answer("GET " + path, http_->Get(path)); }

std::string ApiClient::get_text(const std::string& path) {
  auto r = http_->Get(path);
  if (!r || r->status != 200) throw_answer("GET " + path, r);
  return r->body;
}

json ApiClient::post(const std::string& path, const json& body) {
  return parse_answer("POST " + path, http_->Post(path, body.dump(), "application/json"));
}

json ApiClient::del(const std::string& path) { return parse_answer("DELETE " + path, http_->Delete(path)); }

std::string trim_token(const std::string& text) {
  size_t b = 0, e = text.size();
  while (b < e && std::isspace(static_cast<unsigned char>(text[b]))) ++b;
  while (e > b && std::isspace(static_cast<unsigned char>(text[e - 1]))) --e;
  return text.substr(b, e - b);
}

std::string read_token(const std::optional<std::string>& token_file) {
  if (token_file) {
    std::ifstream f(*token_file);
    if (!f) throw ConfigError("--token-file", "cannot read the token file");
    std::stringstream ss;
    ss << f.rdbuf();
    std::string t = trim_token(ss.str());
    if (t.empty()) throw ConfigError("--token-file", "the token file is empty (or only whitespace)");
    return t;
  }
  const char* env = std::getenv("REGOCAL_TOKEN");
  return env ? trim_token(env) : std::string();
}

}  // namespace regocal
