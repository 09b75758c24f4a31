// The module nldob_kernels._core: each translation unit adds its functions (add_*, declared in common.hpp).
#include "common.hpp"

NB_MODULE(_core, m)
{
  m.doc() = "nldob's compiled observer kernels.";
  m.attr("PINOCCHIO_VERSION") = PINOCCHIO_VERSION;
  m.def(
    "nv", [](nb::handle model) { return nldob_kernels::extract<nldob_kernels::Model>(model, "Model").nv; },
    "The model's nv, read in C++: the pin.Model handed over is the one this module was built for.");
  nldob_kernels::add_ndob(m);
  nldob_kernels::add_exact(m);
  nldob_kernels::add_update(m);
  nldob_kernels::add_momentum(m);
  nldob_kernels::add_kalman(m);
  nldob_kernels::add_higher_order(m);
  nldob_kernels::add_sliding_mode(m);
}
