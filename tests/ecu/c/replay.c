/* Test driver of the C core: reads an ecu_cal_t, then ecu_inputs_t records, from stdin (raw
 * structs, as cffi lays them out on this machine); writes the initial ecu_state_t, then per
 * step the new ecu_state_t and its ecu_outputs_t. Built with the sanitizers or with a
 * mutant of the core by tests/ecu/c. */
#include <stdio.h>

#include "ecu_core.h"

int main(void)
{
    ecu_cal_t cal;
    ecu_state_t st;
    ecu_inputs_t in;
    ecu_outputs_t out;
    if (fread(&cal, sizeof cal, 1, stdin) != 1) {
        return 2;
    }
    if (!ecu_init(&st, &cal)) {
        return 3;
    }
    fwrite(&st, sizeof st, 1, stdout);
    while (fread(&in, sizeof in, 1, stdin) == 1) {
        ecu_step(&st, &in, &cal, &out);
        fwrite(&st, sizeof st, 1, stdout);
        fwrite(&out, sizeof out, 1, stdout);
    }
    return 0;
}
