#pragma once
// An HTTP error response: status, the offending field (dotted path, query parameter or header;
// empty when none) and a message for the client. Handlers throw it; the router turns it into
// {"error": {"status": ..., "field": ..., "message": ...}}. Messages never carry paths or traces.
#include <stdexcept>
#include <string>

namespace regocal::http {

class HttpError : public std::runtime_error {
 public:
  HttpError(int status, std::string field, const std::string& message)
      : std::runtime_error(message), status_(status), field_(std::move(field)) {}
  int status() const { return status_; }
  const std::string& field() const { return field_; }

 private:
  int status_;
  std::string field_;
};

}  // namespace regocal::http
