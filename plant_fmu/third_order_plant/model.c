/*
 * ThirdOrderPlant: the paper's third-order benchmark plant, eq. (32), plant_fmu/third_order_plant/model.py in C.
 *
 *     x1' = x2,  x2' = x3,  x3' = u + d,  y = x1
 *
 * Integrated exactly (zero-order-hold map of the linear plant). e = d: the benchmark has no parametric
 * uncertainty, so the lumped uncertainty is the d held over the last step (at the start: the d set so
 * far). Inputs (u, d); outputs (x1, x2, x3, e).
 */
#include "fmu_variables.h"
#include "linear3.h"

typedef struct {
    LinearPlant3 plant;
} ThirdOrderPlant;

const size_t model_state_size = sizeof(ThirdOrderPlant);

static const double A[3][3] = {{0.0, 1.0, 0.0}, {0.0, 0.0, 1.0}, {0.0, 0.0, 0.0}};
static const double B[3] = {0.0, 0.0, 1.0}; /* u and d enter alike: a matched disturbance */

int model_build(void *state, const Values *parameters, Message *message)
{
    (void)message;
    const double x0[3] = {real_value(parameters, VR_x1_0), real_value(parameters, VR_x2_0),
                          real_value(parameters, VR_x3_0)};
    linear_plant3_init(&((ThirdOrderPlant *)state)->plant, A, B, B, x0);
    return 0;
}

static void write_outputs(const ThirdOrderPlant *model, double d, double *outputs)
{
    outputs[0] = model->plant.x[0];
    outputs[1] = model->plant.x[1];
    outputs[2] = model->plant.x[2];
    outputs[3] = d;
}

int model_start(void *state, double t0, const double *inputs, double *outputs, Message *message)
{
    (void)t0;
    (void)message;
    write_outputs(state, inputs[1], outputs);
    return 0;
}

int model_step(void *state, double t, double h, const double *inputs, double *outputs, Message *message)
{
    (void)t;
    ThirdOrderPlant *model = state;
    if (linear_plant3_step(&model->plant, inputs[0], inputs[1], h, message))
        return 1;
    write_outputs(model, inputs[1], outputs);
    return 0;
}

int model_check_state(const void *state, const void *built, const Values *values, double time, Message *message)
{
    (void)time;
    const ThirdOrderPlant *model = state;
    const fmi2ValueReference outputs[3] = {VR_x1, VR_x2, VR_x3};
    const char *names[3] = {"plant.x[0]", "plant.x[1]", "plant.x[2]"};
    if (linear_plant3_check(&model->plant, &((const ThirdOrderPlant *)built)->plant, "plant", message))
        return 1;
    for (int i = 0; i < 3; i++)
        if (check_output(model->plant.x[i], values, outputs[i], names[i], message))
            return 1;
    return 0;
}
