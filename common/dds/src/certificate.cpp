#include "cstr/dds/certificate.hpp"

#include <openssl/pem.h>
#include <openssl/x509.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <memory>

#include "cstr/validation.hpp"

namespace cstr::dds {

std::string certificateCommonName(const std::string& dir, const std::string& name) {
  const auto path = (std::filesystem::path(dir) / (name + "_cert.pem")).string();
  const std::unique_ptr<FILE, int (*)(FILE*)> f(std::fopen(path.c_str(), "r"), &std::fclose);
  if (!f) throw ParameterError("security file missing: " + path);
  const std::unique_ptr<X509, void (*)(X509*)> cert(PEM_read_X509(f.get(), nullptr, nullptr, nullptr), &X509_free);
  std::array<char, 256> cn{};
  if (!cert || X509_NAME_get_text_by_NID(X509_get_subject_name(cert.get()), NID_commonName, cn.data(),
                                         static_cast<int>(cn.size())) <= 0)
    throw ParameterError(path + " is not a PEM certificate with a subject CN");
  return cn.data();
}

}  // namespace cstr::dds
