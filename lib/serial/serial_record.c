/* Recording: every raw byte read goes to the output file as it came, so a run can
 * be replayed exactly. A write that fails stops the recording (said once), never
 * the reading. */
#include "serial/serial.h"

#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <string.h>
#include <unistd.h>

int serial_recorder_open(serial_recorder *rec, const char *path)
{
    snprintf(rec->path, sizeof rec->path, "%s", path);
    rec->fd = open(path, O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
    return rec->fd < 0 ? -1 : 0;
}

int serial_recorder_write(serial_recorder *rec, const uint8_t *data, size_t n)
{
    if (rec->fd < 0)
        return 0;
    while (n > 0) {
        ssize_t w = write(rec->fd, data, n);
        if (w < 0 && errno == EINTR)
            continue;
        if (w <= 0) {
            int saved = w < 0 ? errno : EIO;
            close(rec->fd);
            rec->fd = -1;
            errno = saved;
            return -1;
        }
        data += w;
        n -= (size_t)w;
    }
    return 0;
}

void serial_recorder_close(serial_recorder *rec)
{
    if (rec->fd >= 0)
        close(rec->fd);
    rec->fd = -1;
}
