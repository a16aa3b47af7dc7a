/* A whole file as a NUL-terminated string (malloc'd; NULL if unreadable):
 * how the examples and tests read a scenario file before nnadapt_controller_from_toml. */
#ifndef NNADAPT_EXAMPLES_READ_FILE_H
#define NNADAPT_EXAMPLES_READ_FILE_H
#include <stdio.h>
#include <stdlib.h>

static char *read_file(const char *path) {
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    rewind(f);
    char *s = n >= 0 ? malloc((size_t)n + 1) : NULL;
    if (s && fread(s, 1, (size_t)n, f) != (size_t)n) { free(s); s = NULL; }
    if (s) s[n] = 0;
    fclose(f);
    return s;
}
#endif
