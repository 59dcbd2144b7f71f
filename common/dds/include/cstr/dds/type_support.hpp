#pragma once
// The Fast DDS type support (the generated *PubSubType) of each wire type, named once: an
// endpoint is then declared by its message alone, `dds::Writer<msg::Command>`, and services
// never spell a Fast DDS type. Specialised for every topic type in topics.hpp.
namespace cstr::dds {

template <class T>
struct TypeSupportOf;

}  // namespace cstr::dds
