/* Benchmark driver of the C core: reads an ecu_cal_t and ecu_inputs_t records from stdin (as
 * tests/ecu/c/replay.c does), then steps a fresh core through all of them REPEAT times
 * (argv[1]) and prints the nanoseconds per step. */
#define _POSIX_C_SOURCE 199309L /* clock_gettime under -std=c99 */
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "ecu_core.h"

#define MAX_STEPS 100000

static ecu_inputs_t inputs[MAX_STEPS];

int main(int argc, char **argv)
{
    ecu_cal_t cal;
    ecu_state_t st;
    ecu_outputs_t out;
    long repeat = (argc > 1) ? atol(argv[1]) : 1;
    size_t n = 0;
    long r;
    size_t i;
    long long sink = 0;
    struct timespec t0, t1;
    if (fread(&cal, sizeof cal, 1, stdin) != 1) {
        return 2;
    }
    while (n < MAX_STEPS && fread(&inputs[n], sizeof inputs[0], 1, stdin) == 1) {
        n++;
    }
    clock_gettime(CLOCK_MONOTONIC, &t0);
    for (r = 0; r < repeat; r++) {
        if (!ecu_init(&st, &cal)) {
            return 3;
        }
        for (i = 0; i < n; i++) {
            ecu_step(&st, &inputs[i], &cal, &out);
            sink += out.clamp_force_req_raw;
        }
    }
    clock_gettime(CLOCK_MONOTONIC, &t1);
    printf("%.2f %lld\n", ((double)(t1.tv_sec - t0.tv_sec) * 1e9 + (double)(t1.tv_nsec - t0.tv_nsec))
                              / ((double)n * (double)repeat), sink);
    return 0;
}
