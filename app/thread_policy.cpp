#include "app/thread_policy.hpp"

#include <unistd.h>

#include <cstdlib>

namespace ipsph {

namespace {

const char* const wait_policy_variable = "OMP_WAIT_POLICY";
const char* const spin_count_variable = "GOMP_SPINCOUNT";

nlohmann::json variable_or_null(const char* name) {
  const char* value = std::getenv(name);
  return value ? nlohmann::json(value) : nlohmann::json(nullptr);
}

}  // namespace

void use_passive_wait_unless_set(char** argv) {
  if (std::getenv(wait_policy_variable) || std::getenv(spin_count_variable)) return;
  if (setenv(wait_policy_variable, "passive", 1) != 0) return;
  execv("/proc/self/exe", argv);
  // The exec failed (no /proc): this process keeps libgomp's default; say so honestly.
  unsetenv(wait_policy_variable);
}

nlohmann::json omp_wait_settings() {
  return {{wait_policy_variable, variable_or_null(wait_policy_variable)},
          {spin_count_variable, variable_or_null(spin_count_variable)}};
}

}  // namespace ipsph
