/* Wine 8 (Debian 12) has no bcryptprimitives.dll, which Rust's standard library on Windows
 * imports for ProcessPrng (its random source, e.g. HashMap seeds). This stand-in forwards
 * to RtlGenRandom; scripts/check-platforms.sh builds it with mingw-w64 and puts it beside the
 * test executables. Not shipped: on Windows 10 and later the system's DLL is used. */
#include <windows.h>
#include <ntsecapi.h>

__declspec(dllexport) BOOL WINAPI ProcessPrng(PBYTE data, SIZE_T len) {
    while (len > 0) {
        ULONG n = len > 0x40000000 ? 0x40000000 : (ULONG)len;
        if (!RtlGenRandom(data, n)) return FALSE;
        data += n;
        len -= n;
    }
    return TRUE;
}
