/*
 * CSV rows of doubles in C, in the text Python's repr gives (auv_cosim.master.recorders.CsvRecorder).
 *
 * Each value is the shortest decimal that reads back to the same double, and of the shortest ones the
 * closest (what repr, David Gay's dtoa in mode 0, gives), written in repr's format ('r'): scientific
 * with at least two exponent digits when the decimal exponent is < -4 or >= 16 ("1e-05", "1.5e+16"),
 * else positional with ".0" for whole values ("0.0001", "123.0"); "nan", "inf", "-inf", "-0.0".
 *
 * The digits come from Grisu3 (F. Loitsch, "Printing floating-point numbers quickly and accurately
 * with integers", PLDI 2010, Figs. 6-7 and section 6; the layout of the V8 double-conversion library's
 * FastDtoa): 64-bit integer arithmetic on the value and its rounding boundaries scaled by a cached power
 * of ten, which either gives the shortest, closest digits or says it cannot be sure (about 0.5% of
 * doubles). Those then take the exact route: of precisions 1..17, the first whose printf "%.*e" (correctly
 * rounded) reads back with strtod to the same double bit for bit. That is repr's answer except where the
 * digits one unit above round-trip while the closer ones below do not, which only a power of two can give
 * (its lower boundary is closer): 46 of them alone, all answered by Grisu3, and the ten powers of two
 * Grisu3 leaves to this route get repr's digits from it (tests/test_output_files.py tries every one).
 *
 * The cached powers of ten (10^k for k = first, first + step, ...: the 64-bit significand rounded to
 * nearest and its binary exponent) are computed exactly in Python and handed over once by
 * set_cached_powers (auv_cosim.master.recorders.cached_powers). With every power (step 1) the scaled
 * exponent lands at the bottom of Loitsch's range, [-60, -57]: at most two digits come from the integral
 * part, by division, and all the others by multiplication (1.3 times faster than with double-conversion's
 * table of every eighth power, measured).
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define MAX_POWERS 1024
#define MIN_TARGET_EXPONENT (-60)   /* the scaled values' binary exponent must lie in [-60, -32] (Loitsch, 5.2) */
#define MAX_TARGET_EXPONENT (-32)
#define SIGNIFICAND_BITS 64
#define MAX_DIGITS 17               /* a double never needs more (IEEE 754, 5.12.2) */

typedef struct { uint64_t f; int e; } diy_fp;  /* f * 2^e */

static uint64_t power_f[MAX_POWERS];
static int power_e[MAX_POWERS];
static int power_first, power_step, power_count;

/* The cached powers of ten: significands f, binary exponents e, for 10^(first + i step); 0 when stored. */
int set_cached_powers(const uint64_t *f, const int *e, int count, int first, int step)
{
    if (count < 1 || count > MAX_POWERS || step < 1)
        return 1;
    for (int i = 0; i < count; i++) {
        power_f[i] = f[i];
        power_e[i] = e[i];
    }
    power_count = count;
    power_first = first;
    power_step = step;
    return 0;
}

/* a * b rounded to the nearest 64-bit significand (ties up), in gcc's and clang's 128-bit integers (10%
 * faster than in 32-bit halves, measured). */
static diy_fp multiply(diy_fp a, diy_fp b)
{
    unsigned __int128 product = (unsigned __int128)a.f * b.f;
    uint64_t high = (uint64_t)(product >> 64) + (uint64_t)((uint64_t)product >> 63);
    return (diy_fp){high, a.e + b.e + SIGNIFICAND_BITS};
}

static diy_fp normalize(diy_fp x)
{
    int shift = __builtin_clzll(x.f);
    return (diy_fp){x.f << shift, x.e - shift};
}

/* Move the last digit towards w while that stays inside the safe interval; 0 when the closest digits
 * cannot be told apart from the neighbours with the precision at hand (Loitsch, section 6). */
static int round_weed(char *digits, int length, uint64_t distance_too_high_w, uint64_t unsafe_interval,
                      uint64_t rest, uint64_t ten_kappa, uint64_t unit)
{
    uint64_t small_distance = distance_too_high_w - unit;
    uint64_t big_distance = distance_too_high_w + unit;
    while (rest < small_distance && unsafe_interval - rest >= ten_kappa &&
           (rest + ten_kappa < small_distance || small_distance - rest >= rest + ten_kappa - small_distance)) {
        digits[length - 1]--;
        rest += ten_kappa;
    }
    if (rest < big_distance && unsafe_interval - rest >= ten_kappa &&
        (rest + ten_kappa < big_distance || big_distance - rest > rest + ten_kappa - big_distance))
        return 0;
    return 2 * unit <= rest && rest <= unsafe_interval - 4 * unit;
}

/* The shortest digits of w inside (low, high), all three scaled to one exponent in [-60, -32]; kappa: the
 * power of ten of the digit after the last one written. 0 when Grisu3 cannot be sure. */
static int digit_gen(diy_fp low, diy_fp w, diy_fp high, char *digits, int *length, int *kappa)
{
    uint64_t unit = 1;
    uint64_t too_low = low.f - unit, too_high = high.f + unit;
    uint64_t unsafe_interval = too_high - too_low;
    int shift = -w.e;
    uint64_t one = (uint64_t)1 << shift;
    uint32_t integrals = (uint32_t)(too_high >> shift);
    uint64_t fractionals = too_high & (one - 1);
    uint32_t divisor = 1;
    *kappa = 0;
    for (uint32_t rest = integrals; rest > 0; rest /= 10) {
        (*kappa)++;
        if (rest >= 10)
            divisor *= 10;
    }
    *length = 0;
    while (*kappa > 0) {
        digits[(*length)++] = (char)('0' + integrals / divisor);
        integrals %= divisor;
        (*kappa)--;
        uint64_t rest = ((uint64_t)integrals << shift) + fractionals;
        if (rest < unsafe_interval)
            return round_weed(digits, *length, too_high - w.f, unsafe_interval, rest, (uint64_t)divisor << shift,
                              unit);
        divisor /= 10;
    }
    for (;;) {
        fractionals *= 10;
        unit *= 10;
        unsafe_interval *= 10;
        digits[(*length)++] = (char)('0' + (int)(fractionals >> shift));
        fractionals &= one - 1;
        (*kappa)--;
        if (fractionals < unsafe_interval)
            return round_weed(digits, *length, (too_high - w.f) * unit, unsafe_interval, fractionals, one, unit);
        if (*length == MAX_DIGITS + 1)
            return 0;
    }
}

/* Grisu3 on a finite positive double: its digits and decimal exponent (value = 0.d1d2... * 10^(exponent + 1),
 * i.e. d1.d2... * 10^exponent); 0 when it cannot be sure. */
static int grisu3(double value, char *digits, int *length, int *exponent)
{
    uint64_t bits;
    memcpy(&bits, &value, sizeof bits);
    uint64_t fraction = bits & (((uint64_t)1 << 52) - 1);
    int biased = (int)((bits >> 52) & 0x7ff);
    diy_fp v = biased ? (diy_fp){fraction | ((uint64_t)1 << 52), biased - 1075} : (diy_fp){fraction, -1074};
    diy_fp w = normalize(v);
    diy_fp plus = normalize((diy_fp){(v.f << 1) + 1, v.e - 1});
    diy_fp minus = (fraction == 0 && biased > 1) ? (diy_fp){(v.f << 2) - 1, v.e - 2} : (diy_fp){(v.f << 1) - 1, v.e - 1};
    minus.f <<= minus.e - plus.e;
    minus.e = plus.e;
    int lowest = MIN_TARGET_EXPONENT - (w.e + SIGNIFICAND_BITS);
    int k = (int)ceil((lowest + SIGNIFICAND_BITS - 1) * 0.30102999566398114);  /* log10(2) */
    int index = (k - power_first - 1) / power_step + 1;
    while (index >= 0 && index < power_count && w.e + power_e[index] + SIGNIFICAND_BITS < MIN_TARGET_EXPONENT)
        index++;
    if (index < 0 || index >= power_count || w.e + power_e[index] + SIGNIFICAND_BITS > MAX_TARGET_EXPONENT)
        return 0;
    diy_fp power = {power_f[index], power_e[index]};
    int decimal = power_first + index * power_step;
    int kappa;
    if (!digit_gen(multiply(minus, power), multiply(w, power), multiply(plus, power), digits, length, &kappa))
        return 0;
    *exponent = kappa - decimal + *length - 1;
    return 1;
}

/* The digits and exponent of printf's "%.*e" text in text; the number of digits. */
static int read_scientific(const char *text, char *digits, int *exponent)
{
    int n = 0;
    for (; *text != 'e'; text++)
        if (*text >= '0' && *text <= '9')
            digits[n++] = *text;
    *exponent = atoi(text + 1);
    return n;
}

/* printf's correctly rounded digits of value at precision (1..17); 1 when they read back to value with strtod. */
static int round_trips(double value, int precision, char *digits, int *n, int *exponent)
{
    char text[40];
    snprintf(text, sizeof text, "%.*e", precision - 1, value);
    *n = read_scientific(text, digits, exponent);
    return strtod(text, NULL) == value;
}

/* The exact route for a finite positive double (see the file's comment); the number of digits. Unless the
 * double is a power of two its rounding interval is symmetric, so the correctly rounded digits at one
 * precision are at least as close as those at the one before and the shortest precision that round-trips
 * is found by bisection; a power of two is searched upwards. */
static int shortest_by_strtod(double value, char *digits, int *exponent)
{
    uint64_t bits;
    memcpy(&bits, &value, sizeof bits);
    int n;
    if ((bits & (((uint64_t)1 << 52) - 1)) == 0 && ((bits >> 52) & 0x7ff) > 1) {
        for (int precision = 1; precision < MAX_DIGITS; precision++)
            if (round_trips(value, precision, digits, &n, exponent))
                return n;
        round_trips(value, MAX_DIGITS, digits, &n, exponent);  /* 17 digits always round-trip */
        return n;
    }
    int low = 1, high = MAX_DIGITS;  /* the shortest lies in [low, high] */
    while (low < high) {
        int middle = (low + high) / 2;
        if (round_trips(value, middle, digits, &n, exponent))
            high = middle;
        else
            low = middle + 1;
    }
    round_trips(value, low, digits, &n, exponent);
    return n;
}

/* value as repr writes it, at out; the end of the text. */
static char *put_double(char *out, double value)
{
    if (isnan(value)) {
        memcpy(out, "nan", 3);
        return out + 3;
    }
    if (signbit(value)) {
        *out++ = '-';
        value = -value;
    }
    if (isinf(value)) {
        memcpy(out, "inf", 3);
        return out + 3;
    }
    if (value == 0.0) {
        memcpy(out, "0.0", 3);
        return out + 3;
    }
    char digits[MAX_DIGITS + 2];
    int n, e;
    if (!grisu3(value, digits, &n, &e))
        n = shortest_by_strtod(value, digits, &e);
    if (e < -4 || e >= 16) {
        *out++ = digits[0];
        if (n > 1) {
            *out++ = '.';
            memcpy(out, digits + 1, (size_t)(n - 1));
            out += n - 1;
        }
        *out++ = 'e';
        *out++ = e < 0 ? '-' : '+';
        int a = abs(e);
        if (a >= 100)
            *out++ = (char)('0' + a / 100);
        *out++ = (char)('0' + a / 10 % 10);
        *out++ = (char)('0' + a % 10);
    } else if (e >= 0) {
        int whole = e + 1;  /* digits before the point */
        if (n <= whole) {
            memcpy(out, digits, (size_t)n);
            memset(out + n, '0', (size_t)(whole - n));
            out += whole;
            memcpy(out, ".0", 2);
            out += 2;
        } else {
            memcpy(out, digits, (size_t)whole);
            out += whole;
            *out++ = '.';
            memcpy(out, digits + whole, (size_t)(n - whole));
            out += n - whole;
        }
    } else {
        memcpy(out, "0.", 2);
        out += 2;
        memset(out, '0', (size_t)(-e - 1));
        out += -e - 1;
        memcpy(out, digits, (size_t)n);
        out += n;
    }
    return out;
}

/* rows CSV lines into out: times[r], then values[r * width + columns[c]] for c < count, comma-separated,
 * each line ended by '\n'; out holds at least rows * (count + 1) * 25 bytes. The bytes written. */
long format_rows(const double *times, const double *values, long width, long rows, const long *columns, long count,
                 char *out)
{
    char *end = out;
    for (long r = 0; r < rows; r++) {
        const double *row = values + r * width;
        end = put_double(end, times[r]);
        for (long c = 0; c < count; c++) {
            *end++ = ',';
            end = put_double(end, row[columns[c]]);
        }
        *end++ = '\n';
    }
    return (long)(end - out);
}
