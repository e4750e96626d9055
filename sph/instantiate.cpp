#include "sph/density.hpp"
#include "sph/sampling.hpp"
#include "sph/world.hpp"
namespace ipsph { template class CellGrid<2>; template class CellGrid<3>; }
