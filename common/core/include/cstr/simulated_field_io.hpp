#pragma once
// The simulator as a field backend: the CVODE-integrated reactor behind FieldIo, as cstr-plant
// has always run it, and the process the virtual PLC (cstr-vplc) hides behind its registers.
#include "cstr/field_io.hpp"
#include "cstr/plant.hpp"

namespace cstr {

class SimulatedFieldIo final : public FieldIo {
 public:
  /// period: the sample [model min] each read() integrates; the input starts at params.d_s.
  SimulatedFieldIo(VanDeVusseParams params, ReactorState x0, double period, CvodeOptions options = {});
  /// The first call returns x0; every later one integrates one period with the input last written.
  FieldReading read() override;
  void write(const FieldCommand& command) override;
  std::vector<FieldEvent> takeEvents() override;
  [[nodiscard]] std::string source() const override { return "simulator"; }
  [[nodiscard]] const NonlinearReactorPlant& reactor() const noexcept { return reactor_; }

 private:
  NonlinearReactorPlant reactor_;
  double period_;
  FieldCommand command_;
  bool started_ = false;
  std::vector<FieldEvent> events_;
};

}  // namespace cstr
