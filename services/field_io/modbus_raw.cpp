#include "cstr/field_io/modbus_raw.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>

#include <cerrno>
#include <cmath>
#include <cstring>

namespace cstr::field_io {

bool readFrameRest(int fd, uint8_t* frame, std::size_t have, std::size_t want, double timeout_s) {
  const int ms = static_cast<int>(std::ceil(timeout_s * 1e3));
  while (have < want) {
    pollfd p{fd, POLLIN, 0};
    const int ready = ::poll(&p, 1, ms);
    if (ready == -1 && errno == EINTR) continue;
    if (ready == 0) errno = ETIMEDOUT;
    if (ready <= 0) return false;
    const ssize_t n = ::recv(fd, frame + have, want - have, 0);
    if (n == 0) errno = ECONNRESET;
    if (n <= 0) {
      if (n == -1 && errno == EINTR) continue;
      return false;
    }
    have += static_cast<std::size_t>(n);
  }
  return true;
}

bool sendFrame(int fd, std::span<const uint8_t> frame) {
  std::size_t sent = 0;
  while (sent < frame.size()) {
    // MSG_NOSIGNAL: a client that left is an error here, not a SIGPIPE for the whole program.
    const ssize_t n = ::send(fd, frame.data() + sent, frame.size() - sent, MSG_NOSIGNAL);
    if (n == -1 && errno == EINTR) continue;
    if (n <= 0) return false;
    sent += static_cast<std::size_t>(n);
  }
  return true;
}

std::optional<uint32_t> peerIpv4(int fd, std::string& text) {
  sockaddr_storage a{};
  socklen_t n = sizeof a;
  text = "an unknown peer";
  if (::getpeername(fd, reinterpret_cast<sockaddr*>(&a), &n) != 0) return std::nullopt;
  char b[INET6_ADDRSTRLEN] = {};
  if (a.ss_family == AF_INET) {
    const auto* v4 = reinterpret_cast<const sockaddr_in*>(&a);
    ::inet_ntop(AF_INET, &v4->sin_addr, b, sizeof b);
    text = std::string(b) + ":" + std::to_string(ntohs(v4->sin_port));
    return ntohl(v4->sin_addr.s_addr);
  }
  if (a.ss_family != AF_INET6) return std::nullopt;
  const auto* v6 = reinterpret_cast<const sockaddr_in6*>(&a);
  ::inet_ntop(AF_INET6, &v6->sin6_addr, b, sizeof b);
  text = "[" + std::string(b) + "]:" + std::to_string(ntohs(v6->sin6_port));
  if (!IN6_IS_ADDR_V4MAPPED(&v6->sin6_addr)) return std::nullopt;  // the allow-list is IPv4
  uint32_t v4 = 0;
  std::memcpy(&v4, v6->sin6_addr.s6_addr + 12, 4);
  return ntohl(v4);
}

}  // namespace cstr::field_io
