#pragma once
/// A broken invariant is a bug (STYLE.md): ROD_CHECK prints file:line and aborts.
/// No input may reach one; input errors return rod::Expected instead.
#include <cstdio>
#include <cstdlib>

#define ROD_CHECK(cond)                                                              \
  do {                                                                               \
    if (!(cond)) {                                                                   \
      std::fprintf(stderr, "%s:%d: ROD_CHECK failed: %s\n", __FILE__, __LINE__, #cond); \
      std::abort();                                                                  \
    }                                                                                \
  } while (0)
