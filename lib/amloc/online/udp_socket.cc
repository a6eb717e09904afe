#include "amloc/online/udp_socket.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstring>

namespace amloc::online {
namespace {

bool MakeAddress(const std::string& host, int port, sockaddr_in* addr, std::string* error) {
  std::memset(addr, 0, sizeof(*addr));
  addr->sin_family = AF_INET;
  addr->sin_port = htons(static_cast<uint16_t>(port));
  std::string numeric;
  if (!ResolveIpv4(host, &numeric) || inet_pton(AF_INET, numeric.c_str(), &addr->sin_addr) != 1) {
    if (error != nullptr) *error = "cannot resolve host '" + host + "'";
    return false;
  }
  return true;
}

int TimeoutMs(double timeout_s) {
  if (!(timeout_s > 0.0)) return 0;
  return static_cast<int>(std::ceil(timeout_s * 1000.0));
}

}  // namespace

bool ResolveIpv4(const std::string& host, std::string* address) {
  in_addr probe{};
  if (inet_pton(AF_INET, host.c_str(), &probe) == 1) {
    *address = host;
    return true;
  }
  addrinfo hints{};
  hints.ai_family = AF_INET;
  hints.ai_socktype = SOCK_DGRAM;
  addrinfo* result = nullptr;
  if (getaddrinfo(host.c_str(), nullptr, &hints, &result) != 0 || result == nullptr) return false;
  char buffer[INET_ADDRSTRLEN] = {0};
  const auto* sin = reinterpret_cast<const sockaddr_in*>(result->ai_addr);
  const bool ok = inet_ntop(AF_INET, &sin->sin_addr, buffer, sizeof(buffer)) != nullptr;
  freeaddrinfo(result);
  if (ok) *address = buffer;
  return ok;
}

UdpSocket::~UdpSocket() { Close(); }

UdpSocket::UdpSocket(UdpSocket&& other) noexcept : fd_(other.fd_), local_port_(other.local_port_) {
  other.fd_ = -1;
  other.local_port_ = 0;
}

UdpSocket& UdpSocket::operator=(UdpSocket&& other) noexcept {
  if (this != &other) {
    Close();
    fd_ = other.fd_;
    local_port_ = other.local_port_;
    other.fd_ = -1;
    other.local_port_ = 0;
  }
  return *this;
}

bool UdpSocket::Open(const std::string& bind_host, int port, std::string* error) {
  Close();
  if (port < 0 || port > 65535) {
    if (error != nullptr) *error = "port " + std::to_string(port) + " out of range";
    return false;
  }
  sockaddr_in addr{};
  if (!MakeAddress(bind_host, port, &addr, error)) return false;
  const int fd = ::socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd < 0) {
    if (error != nullptr) *error = std::string("socket(): ") + std::strerror(errno);
    return false;
  }
  if (::bind(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)) != 0) {
    if (error != nullptr) {
      *error =
          "cannot bind UDP " + bind_host + ":" + std::to_string(port) + ": " + std::strerror(errno);
    }
    ::close(fd);
    return false;
  }
  sockaddr_in bound{};
  socklen_t len = sizeof(bound);
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&bound), &len);
  fd_ = fd;
  local_port_ = ntohs(bound.sin_port);
  return true;
}

void UdpSocket::Close() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
  local_port_ = 0;
}

bool UdpSocket::SendTo(const UdpEndpoint& to, const void* data, size_t size, std::string* error) {
  if (fd_ < 0) {
    if (error != nullptr) *error = "socket not open";
    return false;
  }
  sockaddr_in addr{};
  if (!MakeAddress(to.host, to.port, &addr, error)) return false;
  const ssize_t sent = ::sendto(fd_, data, size, MSG_NOSIGNAL,
                                reinterpret_cast<const sockaddr*>(&addr), sizeof(addr));
  if (sent != static_cast<ssize_t>(size)) {
    if (error != nullptr) {
      *error = "sendto " + to.host + ":" + std::to_string(to.port) + ": " + std::strerror(errno);
    }
    return false;
  }
  return true;
}

bool UdpSocket::Receive(std::vector<uint8_t>* data, double timeout_s, UdpEndpoint* from) {
  if (fd_ < 0) return false;
  pollfd p{fd_, POLLIN, 0};
  if (::poll(&p, 1, TimeoutMs(timeout_s)) <= 0 || (p.revents & POLLIN) == 0) return false;
  data->resize(65536);
  sockaddr_in addr{};
  socklen_t len = sizeof(addr);
  const ssize_t n =
      ::recvfrom(fd_, data->data(), data->size(), 0, reinterpret_cast<sockaddr*>(&addr), &len);
  if (n < 0) {
    data->clear();
    return false;
  }
  data->resize(static_cast<size_t>(n));
  if (from != nullptr) {
    char buffer[INET_ADDRSTRLEN] = {0};
    inet_ntop(AF_INET, &addr.sin_addr, buffer, sizeof(buffer));
    from->host = buffer;
    from->port = ntohs(addr.sin_port);
  }
  return true;
}

std::vector<size_t> WaitReadable(const std::vector<const UdpSocket*>& sockets, double timeout_s) {
  std::vector<pollfd> fds;
  std::vector<size_t> index;
  for (size_t i = 0; i < sockets.size(); ++i) {
    if (sockets[i] == nullptr || !sockets[i]->is_open()) continue;
    fds.push_back(pollfd{sockets[i]->fd(), POLLIN, 0});
    index.push_back(i);
  }
  std::vector<size_t> readable;
  if (fds.empty()) {
    if (timeout_s > 0) ::poll(nullptr, 0, TimeoutMs(timeout_s));
    return readable;
  }
  if (::poll(fds.data(), fds.size(), TimeoutMs(timeout_s)) <= 0) return readable;
  for (size_t k = 0; k < fds.size(); ++k) {
    if ((fds[k].revents & POLLIN) != 0) readable.push_back(index[k]);
  }
  return readable;
}

}  // namespace amloc::online
