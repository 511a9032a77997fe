#pragma once
#include <string>

namespace px {
/// Version of px-hpc and of the libraries it was built with (for --version and logs).
std::string about();
} // namespace px
