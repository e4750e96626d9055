#include "scenes/scene.hpp"

namespace ipsph {

namespace {

template <typename Enum>
std::string word_of(const std::vector<Spelling<Enum>>& words, Enum value) {
  for (const Spelling<Enum>& spelling : words)
    if (spelling.value == value) return spelling.word;
  return "?";  // not reached: every value has its word
}

}  // namespace

std::string to_string(IpHessianModel model) { return word_of(ip_hessian_words, model); }
std::string to_string(IpLinearSolve solve) { return word_of(ip_linear_words, solve); }
std::string to_string(IpStartPoint start) { return word_of(ip_start_point_words, start); }
std::string to_string(IpMinimizer minimizer) { return word_of(ip_minimizer_words, minimizer); }
std::string to_string(IpBulkModel model) { return word_of(ip_bulk_model_words, model); }
std::string to_string(IpCurvatureStep mode) {
  return mode == IpCurvatureStep::automatic ? "auto" : mode == IpCurvatureStep::on ? "true" : "false";
}
std::string to_string(OnIterationCap policy) { return word_of(on_iteration_cap_words, policy); }

}  // namespace ipsph
