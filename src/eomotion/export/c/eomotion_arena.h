/* eomotion export: no heap at all. Forced into DAQP's sources (-include) when the QP is
 * condensed on the target: their malloc, calloc and free take and give back memory of the
 * generator state's own arena (a static array inside eomotion_<gen>), never the heap.
 *
 * The arena is emptied before every QP set-up; init sets up the largest one, so a generator
 * that initialised never runs out (init fails instead, with EOMOTION_ERR_INIT).
 */
#ifndef EOMOTION_ARENA_H
#define EOMOTION_ARENA_H

#include <stdlib.h>
#include <string.h>

void *eo_arena_malloc(size_t size);
void *eo_arena_calloc(size_t count, size_t size);
void eo_arena_free(void *p);

#define malloc(size) eo_arena_malloc(size)
#define calloc(count, size) eo_arena_calloc(count, size)
#define free(p) eo_arena_free(p)

#endif
