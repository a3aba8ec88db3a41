/* Opening a device and setting its line: termios for a serial port or a
 * pseudo-terminal, nothing for a regular file (a recording). */
#include "serial/serial.h"

#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <string.h>
#include <sys/stat.h>
#include <termios.h>
#include <unistd.h>

int serial_parse_framing(const char *t, serial_line *line)
{
    if (!t || strlen(t) != 3 || t[0] < '5' || t[0] > '8' || !strchr("NEO", t[1]) ||
        (t[2] != '1' && t[2] != '2'))
        return -1;
    line->data_bits = t[0] - '0';
    line->parity = t[1];
    line->stop_bits = t[2] - '0';
    return 0;
}

static speed_t baud_constant(int baud)
{
    switch (baud) {
    case 1200: return B1200;
    case 2400: return B2400;
    case 4800: return B4800;
    case 9600: return B9600;
    case 19200: return B19200;
    case 38400: return B38400;
    case 57600: return B57600;
    case 115200: return B115200;
    case 230400: return B230400;
    case 460800: return B460800;
    case 921600: return B921600;
    default: return 0;
    }
}

bool serial_baud_supported(int baud) { return baud_constant(baud) != 0; }

int serial_configure(int fd, const serial_line *line)
{
    speed_t speed = baud_constant(line->baud);
    if (!speed) {
        errno = EINVAL;
        return -1;
    }
    struct termios tio;
    if (tcgetattr(fd, &tio) != 0)
        return -1;
    cfmakeraw(&tio);
    tio.c_cflag &= ~(tcflag_t)(CSIZE | PARENB | PARODD | CSTOPB | CRTSCTS);
    static const tcflag_t sizes[] = {CS5, CS6, CS7, CS8};
    tio.c_cflag |= sizes[line->data_bits - 5] | CLOCAL | CREAD;
    if (line->parity != 'N')
        tio.c_cflag |= PARENB | (line->parity == 'O' ? PARODD : 0);
    if (line->stop_bits == 2)
        tio.c_cflag |= CSTOPB;
    tio.c_cc[VMIN] = 0;
    tio.c_cc[VTIME] = 0;
    if (cfsetispeed(&tio, speed) != 0 || cfsetospeed(&tio, speed) != 0)
        return -1;
    return tcsetattr(fd, TCSANOW, &tio);
}

int serial_open_device(const char *path, const serial_line *line, serial_device *dev, char *why, size_t whylen)
{
    dev->fd = -1;
    dev->is_tty = dev->is_file = false;
    int fd = open(path, O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
    if (fd < 0 && (errno == EACCES || errno == EROFS))
        fd = open(path, O_RDONLY | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
    if (fd < 0) {
        snprintf(why, whylen, "cannot open: %s", strerror(errno));
        return SERIAL_OPEN_MISSING;
    }
    struct stat st;
    if (fstat(fd, &st) != 0 || S_ISDIR(st.st_mode)) {
        snprintf(why, whylen, "cannot read: %s", S_ISDIR(st.st_mode) ? "a directory, not a device" : strerror(errno));
        close(fd);
        return SERIAL_OPEN_UNREADABLE;
    }
    dev->is_tty = isatty(fd);
    dev->is_file = S_ISREG(st.st_mode);
    if (dev->is_tty && serial_configure(fd, line) != 0) {
        snprintf(why, whylen, "cannot set the line: %s", strerror(errno));
        close(fd);
        dev->is_tty = dev->is_file = false;
        return SERIAL_OPEN_LINE;
    }
    if (dev->is_file) {
        /* A recording: read on the replay timer, not on readiness. */
        int flags = fcntl(fd, F_GETFL);
        fcntl(fd, F_SETFL, flags & ~O_NONBLOCK);
    }
    dev->fd = fd;
    return SERIAL_OPEN_OK;
}
