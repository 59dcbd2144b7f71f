#pragma once
// What a participant's own DDS Security identity certificate says about it.
#include <string>

namespace cstr::dds {

/// The CN of the identity certificate that DDS Security gives the participant `name` from `dir`
/// (dir/name_cert.pem): the subject every other secured participant authenticates it as, so what
/// a request's tool must say (cstr/request_identity.hpp). Throws ParameterError naming the file
/// if it is missing or holds no certificate with a CN.
std::string certificateCommonName(const std::string& dir, const std::string& name);

}  // namespace cstr::dds
