// Who may talk to the viewer: the Host header check (against DNS rebinding) and the token of a
// non-default bind. Plain functions of strings, so the rules read in one place.
#pragma once

#include <string>

namespace isospline::view {

// The bind address needs no token only when it is the default, 127.0.0.1: any other --host
// (another loopback address, a LAN address, 0.0.0.0) may be reachable by others.
bool needsToken(const std::string& host);

// A 128-bit random token, 32 hex digits (std::random_device).
std::string randomToken();

// Comparison whose time does not depend on where the strings differ.
bool sameToken(const std::string& a, const std::string& b);

// Whether a request's Host header names the address the server is bound to: exactly
// "HOST:PORT" (IPv6 as "[HOST]:PORT"); for a loopback bind also "localhost:PORT"; for a wildcard
// bind (0.0.0.0, ::) any IP literal with that port (a DNS name is what a rebinding attack needs,
// an IP literal cannot be rebound). An empty or missing Host is refused.
bool hostAllowed(const std::string& hostHeader, const std::string& boundHost, int port);

// The value of cookie `name` in a Cookie header ("a=1; b=2"), or "".
std::string cookieValue(const std::string& cookieHeader, const std::string& name);

}  // namespace isospline::view
