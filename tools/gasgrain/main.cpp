// Temporary entry point while the CLI is being written.
#include <cstdio>
int main() { std::puts("gasgrain: CLI under construction"); return 0; }
