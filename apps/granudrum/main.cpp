// granudrum command-line program: parses arguments and calls the library.
#include <cstdio>

int main() {
  std::puts("granudrum " GRANUDRUM_VERSION);
  return 0;
}
