// A small IPv4 UDP socket for the real drone links and their fakes:
// non-blocking, bound to a chosen local port (0: an ephemeral port the kernel
// picks, so parallel tests never clash), receive with a timeout (poll(2)).
// Hosts are numeric IPv4 addresses or names resolved with getaddrinfo.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace amloc::online {

struct UdpEndpoint {
  std::string host;  // dotted IPv4
  int port = 0;
  bool operator==(const UdpEndpoint& o) const { return host == o.host && port == o.port; }
};

class UdpSocket {
 public:
  UdpSocket() = default;
  ~UdpSocket();
  UdpSocket(const UdpSocket&) = delete;
  UdpSocket& operator=(const UdpSocket&) = delete;
  UdpSocket(UdpSocket&& other) noexcept;
  UdpSocket& operator=(UdpSocket&& other) noexcept;

  // Binds to bind_host:port (port 0: ephemeral; bind_host "0.0.0.0" for any
  // interface). False with *error (one line naming the address) on failure.
  bool Open(const std::string& bind_host, int port, std::string* error);
  bool is_open() const { return fd_ >= 0; }
  void Close();
  // The bound local port (after Open).
  int local_port() const { return local_port_; }

  // Sends one datagram; false (and *error if given) if the kernel refused it.
  bool SendTo(const UdpEndpoint& to, const void* data, size_t size, std::string* error = nullptr);
  bool SendTo(const UdpEndpoint& to, const std::string& text, std::string* error = nullptr) {
    return SendTo(to, text.data(), text.size(), error);
  }

  // Waits up to timeout_s (0: just checks) for one datagram; true and the
  // bytes (and the sender, if asked) when one arrived.
  bool Receive(std::vector<uint8_t>* data, double timeout_s, UdpEndpoint* from = nullptr);

  int fd() const { return fd_; }

 private:
  int fd_ = -1;
  int local_port_ = 0;
};

// Resolves "host" to a dotted IPv4 address; false if it cannot.
bool ResolveIpv4(const std::string& host, std::string* address);

// Waits until one of the sockets is readable or timeout_s passed; returns
// the indices of the readable ones.
std::vector<size_t> WaitReadable(const std::vector<const UdpSocket*>& sockets, double timeout_s);

}  // namespace amloc::online
