/* LD_PRELOAD library for the exit-safety tests: memory released with C++ operator delete
 * is poisoned instead of freed. Every 32-bit word becomes 1, so a later use of a freed
 * reference-counted block (pythonfmu's interpreter state, reset again at process exit)
 * reads a count of 1 and dispatches through the invalid vtable pointer
 * 0x0000000100000001: a certain segmentation fault instead of a random heap corruption. */
#include <malloc.h>
#include <stddef.h>
#include <stdint.h>

static void poison(void *p)
{
    if (p == NULL) return;
    uint32_t *words = p;
    size_t n = malloc_usable_size(p) / sizeof *words;
    for (size_t i = 0; i < n; i++) words[i] = 1;
}

void _ZdlPv(void *p) { poison(p); }
void _ZdlPvm(void *p, size_t size) { (void)size; poison(p); }
void _ZdaPv(void *p) { poison(p); }
void _ZdaPvm(void *p, size_t size) { (void)size; poison(p); }
