#pragma once
// A small client of the regocal HTTP API (docs/openapi.json), for the commands that talk to a
// running `regocal serve` (submit, jobs). Every answer that is not 2xx becomes an ApiError carrying
// the server's status, field and message, so the command can say what the server refused and why.
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>

#include "engine/config/config_reader.hpp"

namespace httplib {
class Client;
}

namespace regocal {

class ApiError : public std::runtime_error {
 public:
  ApiError(int status, std::string field, const std::string& message);
  int status() const { return status_; }
  const std::string& field() const { return field_; }

 private:
  int status_;
  std::string field_;
};

class ApiClient {
 public:
  // `server`: "http://host:port"; `token` empty: no Authorization header (read-only use, or a
  // server without a token).
  ApiClient(const std::string& server, std::string token);
  ~ApiClient();
  ApiClient(const ApiClient&) = delete;
  ApiClient& operator=(const ApiClient&) = delete;

  json get(const std::string& path);
  std::string get_text(const std::string& path);  // a non-JSON body (an SVG plot)
  json post(const std::string& path, const json& body);
  json del(const std::string& path);

 private:
  std::string server_, token_;
  std::unique_ptr<httplib::Client> http_;
};

// The token for a command: --token-file F (trimmed; an empty file is refused with ConfigError
// naming --token-file), else $REGOCAL_TOKEN trimmed, else empty. Whitespace around a token is
// never part of it: a file saved with a newline must give the same token as the variable.
std::string read_token(const std::optional<std::string>& token_file);
std::string trim_token(const std::string& text);

}  // namespace regocal
