# placeholder until the server lands in this commit series
