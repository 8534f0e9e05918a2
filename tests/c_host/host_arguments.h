/*
 * What tests/c_host/fmi2_host.c and fmi3_host.c share: the parsing of their command line (numbers, value
 * references, -p TYPE:VR=VALUE parameters) and the printing of a row of outputs. Included once by each, after
 * it has defined HostValueReference (its FMI version's value reference type), MAX_VARIABLES and
 * usage(message), which prints the message and the host's usage and exits with 2.
 */
#ifndef HOST_ARGUMENTS_H
#define HOST_ARGUMENTS_H

typedef struct {
    char type;
    HostValueReference vr;
    const char *value;
} Parameter;

static double parse_double(const char *text, const char *what)
{
    char *end;
    errno = 0;
    double value = strtod(text, &end);
    if (errno != 0 || end == text || *end != '\0') {
        char message[512];
        snprintf(message, sizeof message, "%s: %s is not a number", what, text);
        usage(message);
    }
    return value;
}

static HostValueReference parse_vr(const char *text, size_t length)
{
    char buffer[32];
    if (length == 0 || length >= sizeof buffer) usage("bad value reference");
    memcpy(buffer, text, length);
    buffer[length] = '\0';
    char *end;
    unsigned long value = strtoul(buffer, &end, 10);
    if (*end != '\0') {
        char message[128];
        snprintf(message, sizeof message, "value reference %s is not an unsigned integer", buffer);
        usage(message);
    }
    return (HostValueReference)value;
}

static size_t parse_vr_list(const char *text, HostValueReference *vrs)
{
    size_t count = 0;
    const char *start = text;
    while (*start) {
        const char *comma = strchr(start, ',');
        size_t length = comma ? (size_t)(comma - start) : strlen(start);
        if (count == MAX_VARIABLES) usage("too many variables");
        vrs[count++] = parse_vr(start, length);
        if (!comma) break;
        start = comma + 1;
    }
    return count;
}

static Parameter parse_parameter(const char *text)
{
    Parameter p;
    const char *equals = strchr(text, '=');
    if (strlen(text) < 4 || text[1] != ':' || equals == NULL || strchr("ribs", text[0]) == NULL) {
        char message[512];
        snprintf(message, sizeof message, "parameter %s is not TYPE:VR=VALUE with TYPE r, i, b or s", text);
        usage(message);
    }
    p.type = text[0];
    p.vr = parse_vr(text + 2, (size_t)(equals - text - 2));
    p.value = equals + 1;
    return p;
}

static void print_outputs(double time, const double *values, size_t count)
{
    printf("%.17g", time);
    for (size_t k = 0; k < count; ++k) printf(" %.17g", values[k]);
    putchar('\n');
}

#endif
