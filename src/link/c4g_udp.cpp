// C4G open exchange over UDP: bind, peer filter, receive with a CLOCK_MONOTONIC deadline, reply.
#include "wtp/c4g_udp.hpp"

#include <arpa/inet.h>
#include <cerrno>
#include <cstring>
#include <ctime>
#include <netinet/in.h>
#include <netinet/ip.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

namespace wtp {

int64_t C4gUdpPort::now_ns() {
  timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return int64_t(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}

C4gUdpPort::~C4gUdpPort() { close(); }

void C4gUdpPort::close() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

bool C4gUdpPort::open(const C4gUdpParams& p, std::string& err) {
  close();
  in_addr bind_a{}, peer_a{};
  if (inet_pton(AF_INET, p.bind.c_str(), &bind_a) != 1) {
    err = "c4g.bind: not an IPv4 address (got " + p.bind + ")";
    return false;
  }
  if (inet_pton(AF_INET, p.peer.c_str(), &peer_a) != 1) {
    err = "c4g.peer: not an IPv4 address (got " + p.peer + ")";
    return false;
  }
  if (p.port < 0 || p.port > 65535) {
    err = "c4g.port: out of range 1..65535 (got " + std::to_string(p.port) + ")";
    return false;
  }
  int fd = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd < 0) {
    err = std::string("c4g: socket: ") + std::strerror(errno);
    return false;
  }
  int one = 1;
  setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  if (p.so_priority >= 0 && setsockopt(fd, SOL_SOCKET, SO_PRIORITY, &p.so_priority, sizeof(int)) != 0) {
    err = std::string("c4g: SO_PRIORITY: ") + std::strerror(errno);
    ::close(fd);
    return false;
  }
  if (p.ip_tos >= 0 && setsockopt(fd, IPPROTO_IP, IP_TOS, &p.ip_tos, sizeof(int)) != 0) {
    err = std::string("c4g: IP_TOS: ") + std::strerror(errno);
    ::close(fd);
    return false;
  }
  if (p.rcvbuf_bytes > 0) setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &p.rcvbuf_bytes, sizeof(int));
  sockaddr_in sa{};
  sa.sin_family = AF_INET;
  sa.sin_addr = bind_a;
  sa.sin_port = htons(uint16_t(p.port));
  if (::bind(fd, reinterpret_cast<sockaddr*>(&sa), sizeof sa) != 0) {
    err = "c4g: bind " + p.bind + ":" + std::to_string(p.port) + ": " + std::strerror(errno);
    ::close(fd);
    return false;
  }
  socklen_t sl = sizeof sa;
  getsockname(fd, reinterpret_cast<sockaddr*>(&sa), &sl);
  local_port_ = ntohs(sa.sin_port);
  fd_ = fd;
  peer_addr_be_ = peer_a.s_addr;
  reply_addr_be_ = peer_a.s_addr;
  reply_port_be_ = 0;
  return true;
}

int C4gUdpPort::receive(uint8_t* buf, int cap, int64_t deadline_ns) {
  if (fd_ < 0 || buf == nullptr || cap <= 0) return -1;
  for (;;) {
    sockaddr_in from{};
    socklen_t fl = sizeof from;
    ssize_t n = ::recvfrom(fd_, buf, size_t(cap), MSG_DONTWAIT | MSG_TRUNC, reinterpret_cast<sockaddr*>(&from), &fl);
    if (n >= 0) {
      if (fl < sizeof from || from.sin_family != AF_INET || from.sin_addr.s_addr != peer_addr_be_) {
        ++foreign_;
        continue;
      }
      reply_addr_be_ = from.sin_addr.s_addr;
      reply_port_be_ = from.sin_port;
      if (n > cap) {
        ++truncated_;
        n = cap;
      }
      return int(n);
    }
    if (errno == EINTR) continue;
    if (errno != EAGAIN && errno != EWOULDBLOCK) {
      if (errno == ECONNREFUSED) continue;  // ICMP from an earlier send; not a receive error
      return -1;
    }
    const int64_t now = now_ns();
    if (now >= deadline_ns) return 0;
    const int64_t left = deadline_ns - now;
    timespec ts{time_t(left / 1000000000LL), long(left % 1000000000LL)};
    pollfd pfd{fd_, POLLIN, 0};
    int r = ::ppoll(&pfd, 1, &ts, nullptr);
    if (r < 0 && errno != EINTR) return -1;
  }
}

bool C4gUdpPort::send(const uint8_t* buf, int len) {
  if (fd_ < 0 || buf == nullptr || len <= 0 || reply_port_be_ == 0) return false;
  sockaddr_in to{};
  to.sin_family = AF_INET;
  to.sin_addr.s_addr = reply_addr_be_;
  to.sin_port = reply_port_be_;
  for (;;) {
    ssize_t n = ::sendto(fd_, buf, size_t(len), 0, reinterpret_cast<const sockaddr*>(&to), sizeof to);
    if (n == len) return true;
    if (n < 0 && errno == EINTR) continue;
    ++send_errors_;
    return false;
  }
}

}  // namespace wtp
