/*
 * Values and checks of the shared FMI layer: reading the values a model is built from, the checks of
 * parameter values (the same rules and messages as auv_cosim/fmi/checks.py), and Python's repr of a
 * double, so that a message names a value exactly as the Python FMU names it.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "layer.h"

double real_value(const Values *values, fmi2ValueReference vr) { return values->by_vr[vr].real; }

int integer_value(const Values *values, fmi2ValueReference vr) { return values->by_vr[vr].integer; }

int boolean_value(const Values *values, fmi2ValueReference vr) { return values->by_vr[vr].integer != 0; }

const char *string_value(const Values *values, fmi2ValueReference vr) { return values->by_vr[vr].string; }

int fail(Message *message, const char *format, ...)
{
    va_list arguments;
    va_start(arguments, format);
    vsnprintf(message->text, sizeof message->text, format, arguments);
    va_end(arguments);
    return 1;
}

/* The decimal digits and exponent of the shortest %.Ne text that reads back to value (finite, > 0). */
static int shortest_digits(double value, char *digits, int *exponent)
{
    char text[40];
    for (int precision = 0; precision < 17; precision++) {
        snprintf(text, sizeof text, "%.*e", precision, value);
        if (strtod(text, NULL) == value || precision == 16)
            break;
    }
    char *mark = strchr(text, 'e');
    *exponent = atoi(mark + 1);
    int count = 0;
    for (const char *c = text; c < mark; c++)
        if (*c != '.')
            digits[count++] = *c;
    while (count > 1 && digits[count - 1] == '0')
        count--;
    digits[count] = '\0';
    return count;
}

void format_real(char *text, size_t size, double value)
{
    if (isnan(value)) {
        snprintf(text, size, "nan");
        return;
    }
    if (isinf(value)) {
        snprintf(text, size, value > 0 ? "inf" : "-inf");
        return;
    }
    if (value == 0.0) {
        snprintf(text, size, signbit(value) ? "-0.0" : "0.0");
        return;
    }
    char digits[24], body[64];
    int exponent;
    int count = shortest_digits(fabs(value), digits, &exponent);
    const char *sign = value < 0 ? "-" : "";
    if (exponent < -4 || exponent >= 16) { /* Python's repr: d.ddde+XX */
        snprintf(body, sizeof body, "%c%s%s", digits[0], count > 1 ? "." : "", digits + 1);
        snprintf(text, size, "%s%se%c%02d", sign, body, exponent < 0 ? '-' : '+', abs(exponent));
    } else if (exponent < 0) { /* 0.000ddd */
        snprintf(text, size, "%s0.%0*d%s", sign, -exponent - 1, 0, digits);
        if (-exponent - 1 == 0)
            snprintf(text, size, "%s0.%s", sign, digits);
    } else { /* ddd.ddd, at least one digit after the point */
        int point = exponent + 1;
        char integral[24], fraction[24];
        for (int i = 0; i < point; i++)
            integral[i] = i < count ? digits[i] : '0';
        integral[point] = '\0';
        snprintf(fraction, sizeof fraction, "%s", count > point ? digits + point : "0");
        snprintf(text, size, "%s%s.%s", sign, integral, fraction);
    }
}

void format_tuple(char *text, size_t size, const double *values, int count)
{
    char shown[40];
    size_t used = (size_t)snprintf(text, size, "(");
    for (int i = 0; i < count && used < size; i++) {
        format_real(shown, sizeof shown, values[i]);
        used += (size_t)snprintf(text + used, size - used, "%s%s", i ? ", " : "", shown);
    }
    if (used < size)
        snprintf(text + used, size - used, ")");
}

/* " [unit]" unless the unit is dimensionless or absent, as checks.py writes it. */
static const char *unit_suffix(const VariableInfo *info, char *text, size_t size)
{
    if (info->unit == NULL || strcmp(info->unit, "1") == 0)
        text[0] = '\0';
    else
        snprintf(text, size, " [%s]", info->unit);
    return text;
}

static int check_real(const VariableInfo *info, double value, Message *message)
{
    char shown[40], unit[40];
    format_real(shown, sizeof shown, value);
    unit_suffix(info, unit, sizeof unit);
    const char *name = info->name;
    switch (info->check) {
    case CHECK_FINITE:
        if (!isfinite(value))
            return fail(message, "%s = %s must be a finite number (-inf < %s < inf)%s", name, shown, name, unit);
        return 0;
    case CHECK_POSITIVE:
        if (!(0.0 < value && value < INFINITY))
            return fail(message, "%s = %s must be positive and finite (0 < %s < inf)%s", name, shown, name, unit);
        return 0;
    case CHECK_NON_NEGATIVE:
        if (!(0.0 <= value && value < INFINITY))
            return fail(message, "%s = %s must be non-negative and finite (0 <= %s < inf)%s", name, shown, name,
                        unit);
        return 0;
    case CHECK_OPEN_INTERVAL:
        if (!(info->low < value && value < info->high))
            return fail(message, "%s = %s must be in (%g, %g) (%g < %s < %g)%s", name, shown, info->low, info->high,
                        info->low, name, info->high, unit);
        return 0;
    default:
        return 0;
    }
}

/* ", "-joined list of the choices, as checks.one_of writes it. */
static void choices_text(const VariableInfo *info, char *text, size_t size)
{
    size_t used = 0;
    text[0] = '\0';
    for (int i = 0; i < info->choice_count && used < size; i++) {
        const char *separator = i ? ", " : "";
        if (info->type == TYPE_STRING)
            used += snprintf(text + used, size - used, "%s%s", separator, info->string_choices[i]);
        else
            used += snprintf(text + used, size - used, "%s%d", separator, info->integer_choices[i]);
    }
}

static int check_integer(const VariableInfo *info, int value, Message *message)
{
    char choices[512];
    if (info->check == CHECK_NON_NEGATIVE_INTEGER && value < 0)
        return fail(message, "%s = %d must be a non-negative integer (0 <= %s <= 2147483647)", info->name, value,
                    info->name);
    if (info->check == CHECK_ONE_OF) {
        for (int i = 0; i < info->choice_count; i++)
            if (info->integer_choices[i] == value)
                return 0;
        choices_text(info, choices, sizeof choices);
        return fail(message, "%s = %d is not one of %s", info->name, value, choices);
    }
    return 0;
}

static int check_string(const VariableInfo *info, const char *value, Message *message)
{
    char choices[512];
    if (info->check != CHECK_ONE_OF)
        return 0;
    for (int i = 0; i < info->choice_count; i++)
        if (strcmp(info->string_choices[i], value) == 0)
            return 0;
    choices_text(info, choices, sizeof choices);
    return fail(message, "%s = '%s' is not one of %s", info->name, value, choices);
}

int check_value(const VariableInfo *info, const Value *value, Message *message)
{
    switch (info->type) {
    case TYPE_REAL:
        return check_real(info, value->real, message);
    case TYPE_INTEGER:
        return check_integer(info, value->integer, message);
    case TYPE_STRING:
        return check_string(info, value->string, message);
    default:
        return 0;
    }
}

int check_finite(const char *kind, const char *const *names, const double *values, int count,
                 const char *consequence, Message *message)
{
    char list[MESSAGE_SIZE / 2], shown[40];
    size_t used = 0;
    list[0] = '\0';
    for (int i = 0; i < count; i++) {
        if (isfinite(values[i]) || used >= sizeof list)
            continue;
        format_real(shown, sizeof shown, values[i]);
        used += snprintf(list + used, sizeof list - used, "%s%s = %s", used ? ", " : "", names[i], shown);
    }
    if (used == 0)
        return 0;
    return fail(message, "%s %s: %s", kind, list, consequence);
}
