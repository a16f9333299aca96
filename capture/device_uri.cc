#include "capture/device_uri.h"

#include <cctype>

namespace omnipolar::capture {
namespace {

// %XX escapes in the query, so that a path with '&' or '=' can be passed.
std::string Decode(const std::string& s) {
  std::string out;
  for (size_t i = 0; i < s.size(); ++i) {
    if (s[i] == '%' && i + 2 < s.size() && std::isxdigit(s[i + 1]) && std::isxdigit(s[i + 2])) {
      out += static_cast<char>(std::stoi(s.substr(i + 1, 2), nullptr, 16));
      i += 2;
    } else {
      out += s[i];
    }
  }
  return out;
}

}  // namespace

Result<DeviceUri> ParseDeviceUri(const std::string& text) {
  const size_t sep = text.find("://");
  if (sep == std::string::npos || sep == 0) {
    return Status(ErrorCode::kInvalidArgument,
                  "device URI must look like scheme://target (sim://, aravis://<id-or-ip>, "
                  "v4l2:///dev/videoN, libcamera://<id>, replay://<folder>), got '" +
                      text + "'");
  }
  DeviceUri uri;
  uri.text = text;
  uri.scheme = text.substr(0, sep);
  std::string rest = text.substr(sep + 3);
  const size_t query = rest.find('?');
  uri.target = Decode(rest.substr(0, query));
  if (query != std::string::npos) {
    std::string q = rest.substr(query + 1);
    size_t start = 0;
    while (start <= q.size()) {
      const size_t end = std::min(q.find('&', start), q.size());
      const std::string item = q.substr(start, end - start);
      if (!item.empty()) {
        const size_t eq = item.find('=');
        uri.params[Decode(item.substr(0, eq))] =
            eq == std::string::npos ? "" : Decode(item.substr(eq + 1));
      }
      start = end + 1;
    }
  }
  return uri;
}

}  // namespace omnipolar::capture
