#pragma once
// A fixture for the `layering_detects_forbidden_include` test: optim/ may include only
// common/, so the layering check must reject this file.
#include "energy/energy_term.hpp"
