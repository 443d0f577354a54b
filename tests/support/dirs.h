/*
 * dirs.h - temporary directories in tests: how many entries one holds (to
 * see that nothing, a temporary file say, was left behind) and removing
 * one with its contents.
 */
#ifndef RF_TEST_DIRS_H
#define RF_TEST_DIRS_H

/* Entries of dir besides "." and ".."; -1 when it cannot be opened. */
int dir_count(const char *dir);

/* Removes dir with the files and empty directories in it (one level). */
void dir_remove(const char *dir);

#endif
