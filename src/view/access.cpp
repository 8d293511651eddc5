#include "access.h"

#include <arpa/inet.h>

#include <cstdint>
#include <random>

#include <fmt/format.h>

namespace isospline::view {

namespace {

bool isIpv4(const std::string& s) {
  in_addr a{};
  return inet_pton(AF_INET, s.c_str(), &a) == 1;
}
bool isIpv6(const std::string& s) {
  in6_addr a{};
  return inet_pton(AF_INET6, s.c_str(), &a) == 1;
}
bool isLoopback(const std::string& host) {
  return host == "localhost" || host == "::1" || (isIpv4(host) && host.rfind("127.", 0) == 0);
}
bool isWildcard(const std::string& host) { return host == "0.0.0.0" || host == "::" || host.empty(); }

}  // namespace

bool needsToken(const std::string& host) { return host != "127.0.0.1"; }

std::string randomToken() {
  std::random_device rd;
  std::string token;
  for (int i = 0; i < 4; ++i) token += fmt::format("{:08x}", static_cast<uint32_t>(rd()));
  return token;
}

bool sameToken(const std::string& a, const std::string& b) {
  unsigned char diff = a.size() == b.size() ? 0 : 1;
  for (std::size_t i = 0; i < a.size(); ++i)
    diff |= static_cast<unsigned char>(a[i] ^ (i < b.size() ? b[i] : 0));
  return diff == 0 && !a.empty();
}

bool hostAllowed(const std::string& hostHeader, const std::string& boundHost, int port) {
  if (hostHeader.empty()) return false;
  // Split "name:port" / "[v6]:port".
  std::string name, portText;
  if (hostHeader.front() == '[') {
    const auto close = hostHeader.find(']');
    if (close == std::string::npos || close + 1 >= hostHeader.size() || hostHeader[close + 1] != ':') return false;
    name = hostHeader.substr(1, close - 1);
    portText = hostHeader.substr(close + 2);
  } else {
    const auto colon = hostHeader.rfind(':');
    if (colon == std::string::npos) return false;  // browsers always send the port of a non-80 origin
    name = hostHeader.substr(0, colon);
    portText = hostHeader.substr(colon + 1);
  }
  if (portText != std::to_string(port)) return false;
  if (name == boundHost) return true;
  if (isLoopback(boundHost) && name == "localhost") return true;
  if (isWildcard(boundHost)) return isIpv4(name) || isIpv6(name) || name == "localhost";
  return false;
}

std::string cookieValue(const std::string& cookieHeader, const std::string& name) {
  std::size_t at = 0;
  while (at < cookieHeader.size()) {
    std::size_t end = cookieHeader.find(';', at);
    if (end == std::string::npos) end = cookieHeader.size();
    std::string part = cookieHeader.substr(at, end - at);
    const auto first = part.find_first_not_of(' ');
    if (first != std::string::npos) part = part.substr(first);
    if (part.size() > name.size() && part.compare(0, name.size(), name) == 0 && part[name.size()] == '=')
      return part.substr(name.size() + 1);
    at = end + 1;
  }
  return "";
}

}  // namespace isospline::view
