#pragma once

#include <cstdio>
#include <cstdlib>

// Programmer errors (violated preconditions) abort with file and line; bad input never does:
// it returns a Status and bumps a health counter instead (STYLE.md, habit 9).
#define DELTAMAP_CHECK(cond)                                                                 \
  do {                                                                                       \
    if (!(cond)) {                                                                           \
      std::fprintf(stderr, "%s:%d: DELTAMAP_CHECK failed: %s\n", __FILE__, __LINE__, #cond); \
      std::abort();                                                                          \
    }                                                                                        \
  } while (0)
